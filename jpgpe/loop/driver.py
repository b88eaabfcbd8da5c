"""The host side of ``optimize``: segments of chunks dispatched ahead of the device.

The device runs the logged chunks in *segments* (:func:`jpgpe.loop.steps.make_segment`);
the host plans a segment, dispatches it, and only then waits for the one before, so the
device never idles while the host updates the progress bar or writes a checkpoint.
Segments grow from one chunk until one takes about :data:`TARGET_SECONDS` of device time
(no more than doubling each time); they never mix chunk lengths and end at every
checkpoint. How the chunks are grouped does not change any result: every chunk is the
same compiled computation.
"""
from __future__ import annotations

import time
from typing import Callable, NamedTuple, Sequence

import jax
import numpy as np

#: device seconds a segment aims at (the progress bar updates about this often)
TARGET_SECONDS = 0.25


class Segment(NamedTuple):
    """A dispatched segment: chunks ``start .. stop - 1`` and its (future) outputs."""

    start: int
    stop: int
    carry: object
    curves: object


def plan_stop(start: int, size: int, schedule: Sequence[int], boundary: Callable[[int], int]) -> int:
    """End of the segment from ``start``: ``size`` chunks, cut at a change of chunk length
    and at ``boundary(start)`` (the next chunk count that must be handed to the host)."""
    stop = min(start + size, len(schedule), boundary(start))
    same = start + 1
    while same < stop and schedule[same] == schedule[start]:
        same += 1
    return same


def next_size(size: int, chunks: int, seconds: float) -> int:
    """Chunks in the next segment, from the last one's ``chunks`` in ``seconds``."""
    if seconds <= 0:
        return 2 * size
    return int(np.clip(round(TARGET_SECONDS * chunks / seconds), 1, 2 * size))


def run_segments(segment: Callable, carry, curves, schedule: Sequence[int], done: int,
                 boundary: Callable[[int], int], on_done: Callable) -> tuple:
    """Run chunks ``done ..`` of ``schedule``; ``on_done(segment)`` for each finished one.

    ``segment(length, carry, curves, start, stop)`` is the compiled segment. Returns the
    final ``(carry, curves)``.
    """
    pending, start, size, size_next, last = None, done, 1, 1, None
    while pending is not None or start < len(schedule):
        ahead = None
        if start < len(schedule):
            stop = plan_stop(start, size, schedule, boundary)
            ahead = Segment(start, stop, *segment(schedule[start], carry, curves, start, stop))
            carry, curves, start = ahead.carry, ahead.curves, stop
        if pending is not None:
            jax.block_until_ready(pending.carry.best_reward)
            now = time.perf_counter()
            if last is not None:
                size_next = next_size(size_next, pending.stop - pending.start, now - last)
            last = now
            on_done(pending)
        pending, size = ahead, size_next
    return carry, curves
