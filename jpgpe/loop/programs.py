"""``optimize``'s compiled programs, built once per configuration and reused across calls.

A second ``optimize`` call with the same strategy object, fitness function, sign, layout,
run count and unroll finds the programs of the first one (and ``jax.jit``'s cache finds
their executables), so it compiles nothing. Unhashable fitness functions or strategies
get fresh programs on every call.
"""
from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax

from . import layouts, steps

#: configurations whose programs are kept
CACHE_SIZE = 32


class Programs(NamedTuple):
    """The compiled parts of one ``optimize`` configuration.

    * ``layout``: the :class:`jpgpe.loop.layouts.Layout`.
    * ``init(keys, hyperparams) -> states``: the strategy's ``init``, vmapped over runs.
    * ``segment(length, carry, curves, start, stop) -> (carry, curves)``: chunks
      ``start .. stop - 1`` of ``length`` updates (``length`` static, the rest traced),
      vmapped over runs (:func:`jpgpe.loop.steps.make_segment`).
    """

    layout: layouts.Layout
    init: Callable
    segment: Callable


def build(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
          unroll: int) -> Programs:
    """Fresh :class:`Programs` (nothing compiled until first called)."""
    layout = layouts.make_layout(shard, strategy, num_runs)
    chunk = steps.make_chunk(strategy, fitness_fn, sign, layout, unroll)

    def segment(length, carry, curves, start, stop):
        run = steps.make_segment(chunk, length)
        return jax.vmap(run, in_axes=(0, 0, None, None))(carry, curves, start, stop)

    return Programs(layout, jax.jit(jax.vmap(strategy.init)),
                    jax.jit(segment, static_argnums=0))


_cached = functools.lru_cache(maxsize=CACHE_SIZE)(build)


def programs(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
             unroll: int) -> Programs:
    """The :class:`Programs` of this configuration, from the cache where they can be."""
    try:
        hash((strategy, fitness_fn))
    except TypeError:
        return build(strategy, fitness_fn, sign, shard, num_runs, unroll)
    return _cached(strategy, fitness_fn, sign, shard, num_runs, unroll)
