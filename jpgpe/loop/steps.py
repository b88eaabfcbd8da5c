"""The compiled update, built once here for ``optimize``, the benchmarks and the tests.

* :func:`ask_evaluate_tell` -- one update of one run: sample, evaluate, update.
* :func:`bare_loop` -- ``lax.scan`` of that update alone (what the benchmarks time).
* :func:`make_chunk` -- ``optimize``'s chunk: the update plus best-so-far tracking and the
  non-finite count, scanned, then the value of the search center.
* :func:`make_segment` -- several chunks in one compiled loop, each writing its log point
  into the curves on the device (one host round trip per segment, not per chunk).
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from ..strategy import Strategy
from . import results

Array = jax.Array


def ask_evaluate_tell(strategy: Strategy, fitness_fn: Callable, sign: float = 1.0,
                      layout=None) -> Callable:
    """``step(state, key) -> (state, population, rewards)`` for one run.

    ``rewards = sign · fitness_fn(population)`` are maximised by the strategy. ``layout``
    (a :class:`jpgpe.loop.layouts.Layout`) places the samples over devices.
    """
    place_ask = layout.place_ask if layout is not None else (lambda pop, ask: (pop, ask))
    place_values = layout.place_values if layout is not None else (lambda values: values)

    def step(state, key):
        population, ask_state = place_ask(*strategy.ask(key, state))
        values = place_values(jnp.asarray(fitness_fn(population)).astype(population.dtype))
        rewards = sign * values
        return strategy.tell(state, ask_state, rewards), population, rewards

    return step


def bare_loop(strategy: Strategy, fitness_fn: Callable, num_updates: int,
              unroll: int = 1) -> Callable:
    """``run(state, key) -> state``: ``num_updates`` updates of one run, nothing else."""
    step = ask_evaluate_tell(strategy, fitness_fn)

    def body(carry, _):
        state, key = carry
        key, key_ask = jax.random.split(key)
        return (step(state, key_ask)[0], key), None

    def run(state, key):
        (state, _), _ = jax.lax.scan(body, (state, key), None, length=num_updates,
                                     unroll=unroll)
        return state

    return run


class Carry(NamedTuple):
    """What ``optimize`` carries from update to update, per run."""

    state: Any
    key: Array
    best_reward: Array
    best_params: Array
    num_nonfinite: Array


def init_carry(states, keys: Array, num_params: int, dtype) -> Carry:
    """The carry of R runs before their first update."""
    num_runs = keys.shape[0]
    return Carry(
        state=states,
        key=keys,
        best_reward=jnp.full((num_runs,), -jnp.inf, dtype),
        best_params=jnp.zeros((num_runs, num_params), dtype),
        num_nonfinite=jnp.zeros((num_runs,), jnp.int32),
    )


def _track(carry: Carry, state, key, population, rewards):
    """The next carry, and the mean of this update's finite rewards."""
    finite = jnp.isfinite(rewards)
    ranked = jnp.where(finite, rewards, -jnp.inf)
    i = jnp.argmax(ranked)
    better = ranked[i] > carry.best_reward
    mean = jnp.sum(jnp.where(finite, rewards, 0.0)) / jnp.maximum(finite.sum(), 1)
    return Carry(
        state=state,
        key=key,
        best_reward=jnp.where(better, ranked[i], carry.best_reward),
        best_params=jnp.where(better, population[i], carry.best_params),
        num_nonfinite=carry.num_nonfinite + (~finite).sum(dtype=jnp.int32),
    ), mean


def make_chunk(strategy: Strategy, fitness_fn: Callable, sign: float,
               layout=None, unroll: int = 1) -> Callable:
    """``chunk(carry, length) -> (carry, (mean reward, center value))`` for one run.

    ``length`` updates run in one ``lax.scan`` (``unroll`` per loop iteration); the
    center's value (``sign``-adjusted, i.e. a reward) is one extra, uncounted evaluation.
    """
    step = ask_evaluate_tell(strategy, fitness_fn, sign, layout)

    def update(carry: Carry, _):
        key, key_ask = jax.random.split(carry.key)
        state, population, rewards = step(carry.state, key_ask)
        return _track(carry, state, key, population, rewards)

    def chunk(carry: Carry, length: int):
        carry, means = jax.lax.scan(update, carry, None, length=length, unroll=unroll)
        center = strategy.center(carry.state)
        center_value = jnp.asarray(fitness_fn(center[None]))[0].astype(center.dtype)
        return carry, (means.mean(), sign * center_value)

    return chunk


def make_segment(chunk: Callable, length: int) -> Callable:
    """``segment(carry, curves, start, stop) -> (carry, curves)`` for one run.

    Runs chunks ``start, ..., stop - 1`` (``length`` updates each; ``start`` and ``stop``
    may be traced, so one compilation serves every segment of that chunk length) and writes
    chunk ``i``'s log point into column ``i`` of ``curves`` (:class:`results.Curves`).
    """
    def body(i, pair):
        carry, curves = pair
        carry, (mean, center_value) = chunk(carry, length)
        return carry, results.write_point(curves, i, mean, center_value, carry.best_reward)

    def segment(carry: Carry, curves, start, stop):
        return jax.lax.fori_loop(start, stop, body, (carry, curves))

    return segment
