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

from . import fitness, layouts, steps

#: configurations whose programs are kept
CACHE_SIZE = 32


class Programs(NamedTuple):
    """The compiled parts of one ``optimize`` configuration.

    * ``layout``: the :class:`jpgpe.loop.layouts.Layout`.
    * ``fitness``: the :class:`jpgpe.loop.fitness.Fitness`.
    * ``init(keys, hyperparams) -> (states, fitness states)``: the strategy's ``init`` and
      the fitness's ``init_state`` (with ``fold_in(key, 1)``), vmapped over runs.
    * ``segment(length, carry, curves, start, stop) -> (carry, curves)``: chunks
      ``start .. stop - 1`` of ``length`` updates (``length`` static, the rest traced),
      vmapped over runs (:func:`jpgpe.loop.steps.make_segment`).
    * ``center(states) -> (R, n)``: every run's search center.
    * ``checked``: a list that holds ``True`` once the fitness passed
      :func:`jpgpe.loop.fitness.check` (a cached configuration is checked once).
    """

    layout: layouts.Layout
    fitness: fitness.Fitness
    init: Callable
    segment: Callable
    center: Callable
    checked: list


def build(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
          unroll: int) -> Programs:
    """Fresh :class:`Programs` (nothing compiled until first called)."""
    layout = layouts.make_layout(shard, strategy, num_runs)
    fit = fitness.as_fitness(fitness_fn)
    chunk = steps.make_chunk(strategy, fit, sign, layout, unroll)

    def init(key, hyperparams):
        return strategy.init(key, hyperparams), fit.init_state(jax.random.fold_in(key, 1))

    def segment(length, carry, curves, start, stop):
        run = steps.make_segment(chunk, length)
        return jax.vmap(run, in_axes=(0, 0, None, None))(carry, curves, start, stop)

    return Programs(layout, fit, jax.jit(jax.vmap(init)), jax.jit(segment, static_argnums=0),
                    jax.jit(jax.vmap(strategy.center)), [])


_cached = functools.lru_cache(maxsize=CACHE_SIZE)(build)


def programs(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
             unroll: int) -> Programs:
    """The :class:`Programs` of this configuration, from the cache where they can be."""
    try:
        hash((strategy, fitness_fn))
    except TypeError:
        return build(strategy, fitness_fn, sign, shard, num_runs, unroll)
    return _cached(strategy, fitness_fn, sign, shard, num_runs, unroll)
