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

from . import fitness, keys, layouts, results, steps

#: configurations whose programs are kept
CACHE_SIZE = 32

#: XLA options of the programs of a fitness function (plain or keyed): on a GPU, kernels
#: whose results do not depend on the run (by default XLA may pick, e.g., a reduction whose
#: summation order varies between runs, so that one seed gave two results); no effect on a
#: CPU. Programs of a stateful fitness (rollouts) are compiled without them: MJX's
#: scatters are slow in their deterministic form (docs/PERFORMANCE.md, policy search).
COMPILER_OPTIONS = {"xla_gpu_deterministic_ops": True}


def jit(fn: Callable, deterministic: bool = True, **kwargs) -> Callable:
    """``jax.jit`` with :data:`COMPILER_OPTIONS` where ``deterministic``."""
    return jax.jit(fn, compiler_options=COMPILER_OPTIONS if deterministic else None, **kwargs)


class Programs(NamedTuple):
    """The compiled parts of one ``optimize`` configuration.

    * ``layout``: the :class:`jpgpe.loop.layouts.Layout`.
    * ``fitness``: the :class:`jpgpe.loop.fitness.Fitness`.
    * ``start(raw key, hyperparams, num_points) -> (carry, curves)``: every run's key
      (:func:`jpgpe.loop.keys.run_keys`), the strategy's ``init`` and the fitness's
      ``init_state`` (with ``fold_in(key, 1)``), vmapped over runs, and empty curves of
      ``num_points`` (static) points: one program, one dispatch.
    * ``segment(base, longer, size, carry, curves, start, lengths, last) -> (carry,
      curves)``: ``size`` chunks from ``start`` of ``lengths`` updates each, ``base`` or (if
      ``longer``) ``base + 1`` (the first three static, one compilation per schedule);
      ``last``: whether it is the call's last segment; vmapped over runs
      (:func:`jpgpe.loop.steps.make_chunk`, :func:`~jpgpe.loop.steps.make_segment`).
    * ``center(states) -> (R, n)``: every run's search center.
    * ``end_center(carry) -> (R,)``: the reward of every run's centre, evaluated apart
      (:func:`jpgpe.loop.steps.center_value`), for a call that ends before its last
      segment; compiled only where one does.
    * ``checked``: a list that holds ``True`` once the fitness passed
      :func:`jpgpe.loop.fitness.check` (a cached configuration is checked once).
    """

    layout: layouts.Layout
    fitness: fitness.Fitness
    start: Callable
    segment: Callable
    center: Callable
    end_center: Callable
    checked: list


def build(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
          unroll: int) -> Programs:
    """Fresh :class:`Programs` (nothing compiled until first called)."""
    layout = layouts.make_layout(shard, strategy, num_runs)
    fit = fitness.as_fitness(fitness_fn)

    def init(key, hyperparams):
        return strategy.init(key, hyperparams), fit.init_state(jax.random.fold_in(key, 1))

    def start(key, hyperparams, num_points):
        init_keys, run_keys = keys.run_keys(key, num_runs)
        states, fitness_states = jax.vmap(init)(init_keys, hyperparams)
        carry = steps.init_carry(states, run_keys, strategy.num_params, strategy.dtype,
                                 fitness_states)
        return carry, results.empty_curves(num_runs, num_points, strategy.dtype)

    def segment(base, longer, size, carry, curves, start, lengths, last):
        chunk = steps.make_chunk(strategy, fit, sign, layout, unroll, base, longer)
        in_batch = steps.center_in_batch(fit, layout)
        run = steps.make_segment(chunk, size,
                                 steps.center_value(strategy, fit, sign) if in_batch else None)
        return jax.vmap(run, in_axes=(0, 0, None, None, None))(carry, curves, start, lengths,
                                                               last)

    exact = functools.partial(jit, deterministic=fit.kind != "stateful")
    return Programs(layout, fit, exact(start, static_argnums=2),
                    exact(segment, static_argnums=(0, 1, 2)), exact(jax.vmap(strategy.center)),
                    exact(jax.vmap(steps.center_value(strategy, fit, sign))), [])


_cached = functools.lru_cache(maxsize=CACHE_SIZE)(build)


def programs(strategy, fitness_fn: Callable, sign: float, shard, num_runs: int,
             unroll: int) -> Programs:
    """The :class:`Programs` of this configuration, from the cache where they can be."""
    try:
        hash((strategy, fitness_fn))
    except TypeError:
        return build(strategy, fitness_fn, sign, shard, num_runs, unroll)
    return _cached(strategy, fitness_fn, sign, shard, num_runs, unroll)
