"""The host side of ``optimize``: equal segments of chunks dispatched ahead of the device.

The device runs the logged chunks in *segments* of ``size`` chunks each
(:func:`jpgpe.loop.steps.make_segment`): one compiled program with loops of known trip
counts, so the device never waits for the host inside a segment. The host dispatches the
next segment, and only then waits for the one before, so the device never idles while the
host updates the progress bar or writes a checkpoint. A call runs about :data:`SEGMENTS`
segments; every segment ends at a checkpoint boundary. How the chunks are grouped does not
change any result: every chunk is the same compiled computation.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import numpy as np

#: segments a call aims at (the progress bar advances once per segment)
SEGMENTS = 20


class Segment(NamedTuple):
    """A dispatched segment: chunks ``start .. stop - 1`` and its (future) outputs."""

    start: int
    stop: int
    carry: object
    curves: object


def segment_size(num_chunks: int, every: int | None = None, done: int = 0) -> int:
    """Chunks per segment: the largest divisor of ``num_chunks`` (and of ``every``, the
    checkpoint interval, if given, and of ``done``, the chunks a resumed run has done) that
    is at most ``num_chunks // SEGMENTS`` (or 1)."""
    whole = int(np.gcd.reduce([num_chunks] + ([every] if every else []) + ([done] if done else [])))
    cap = max(1, num_chunks // SEGMENTS)
    return max(d for d in range(1, min(whole, cap) + 1) if whole % d == 0)


def run_segments(segment: Callable, carry, curves, lengths: np.ndarray, size: int,
                 done: int, on_done: Callable) -> tuple:
    """Run chunks ``done ..`` of ``lengths`` (updates per chunk), ``size`` at a time;
    ``on_done(segment)`` for each finished one. ``done`` is a multiple of ``size``.

    ``segment(carry, curves, start, lengths, last)`` is the compiled segment of chunks
    ``start .. start + size - 1`` (``last``: it ends the call). Where ``on_done`` returns
    True the call ends after that segment (the one dispatched ahead of it is dropped).
    Returns the final ``(carry, curves, chunks done)``.
    """
    if done % size:
        raise ValueError(f"segments of {size} chunks cannot start at chunk {done}")
    pending = None
    for start in range(done, len(lengths), size):
        stop = start + size
        ahead = Segment(start, stop, *segment(carry, curves, np.int32(start),
                                              np.asarray(lengths[start:stop], np.int32),
                                              np.bool_(stop == len(lengths))))
        carry, curves = ahead.carry, ahead.curves
        if pending is not None and _finish(pending, on_done):
            return pending.carry, pending.curves, pending.stop
        pending = ahead
    if pending is None:
        return carry, curves, done
    _finish(pending, on_done)
    return carry, curves, pending.stop


def _finish(seg: Segment, on_done: Callable) -> bool:
    jax.block_until_ready(seg.carry.best_reward)
    return bool(on_done(seg))
