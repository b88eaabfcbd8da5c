"""The compiled update, built once here for ``optimize``, the benchmarks and the tests.

* :func:`ask_evaluate_tell` -- one update of one run: sample, evaluate, update.
* :func:`bare_loop` -- ``lax.scan`` of that update alone (what the benchmarks time).
* :func:`make_chunk` -- ``optimize``'s chunk: the update plus best-so-far tracking and the
  non-finite count, scanned, then the value of the search center.
* :func:`make_segment` -- several chunks in one compiled loop of known trip count, their
  log points written into the curves on the device (one host round trip per segment).
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from ..strategy import Strategy
from . import fitness, results

Array = jax.Array


def ask_evaluate_tell(strategy: Strategy, fitness_fn: Callable, sign: float = 1.0,
                      layout=None) -> Callable:
    """``step(state, key) -> (state, population, rewards)`` for one run of a plain or keyed
    fitness (what the benchmarks and tests drive); see :func:`update_with_fitness_state`."""
    fit = fitness.as_fitness(fitness_fn)
    if fit.kind == "stateful":
        raise TypeError("ask_evaluate_tell takes a plain or keyed fitness; a stateful one "
                        "needs update_with_fitness_state")
    update = update_with_fitness_state(strategy, fit, sign, layout)

    def step(state, key):
        state, _, population, rewards, _ = update(state, (), key)
        return state, population, rewards

    return step


def update_with_fitness_state(strategy: Strategy, fit: fitness.Fitness, sign: float = 1.0,
                              layout=None, with_center: bool = False) -> Callable:
    """``update(state, fitness_state, key) -> (state, fitness_state, population, rewards,
    center)``.

    ``rewards = sign * values`` are maximised by the strategy. A keyed or stateful fitness
    evaluates with ``fold_in(key, 1)``; the strategy asks with ``key`` itself, so a plain
    fitness sees exactly the samples it always did. ``layout`` (a
    :class:`jpgpe.loop.layouts.Layout`) places the samples over devices. With
    ``with_center`` the search centre of ``state`` is evaluated in the same call
    (``fit.evaluate_with_center``) and ``center`` is its reward (else None).
    """
    place_ask = layout.place_ask if layout is not None else (lambda pop, ask: (pop, ask))
    place_values = layout.place_values if layout is not None else (lambda values: values)

    def update(state, fitness_state, key):
        population, ask_state = place_ask(*strategy.ask(key, state))
        fit_key, center = jax.random.fold_in(key, 1), None
        if with_center:
            values, center, fitness_state = fit.evaluate_with_center(
                population, strategy.center(state), fit_key, fitness_state)
            center = sign * jnp.asarray(center).astype(population.dtype)
        else:
            values, fitness_state = fit.evaluate(population, fit_key, fitness_state)
        rewards = place_values(sign * jnp.asarray(values).astype(population.dtype))
        return strategy.tell(state, ask_state, rewards), fitness_state, population, rewards, center

    return update


def center_in_batch(fit: fitness.Fitness, layout=None) -> bool:
    """Whether the loop evaluates the search centre as one more row of every update's batch:
    for a stateful fitness (rollouts: their cost is paid per call and hardly grows with
    the rows), unless the layout splits each update's samples over devices."""
    return fit.kind == "stateful" and not (layout is not None and layout.splits_samples)


def center_value(strategy: Strategy, fit: fitness.Fitness, sign: float) -> Callable:
    """``value(carry) -> reward`` of the centre of a run's state: one separate, uncounted
    evaluation (``fit.evaluate_with_center`` of no population) with ``fold_in(key, 2)``
    whose fitness state is dropped."""
    def value(carry):
        center = strategy.center(carry.state)
        _, value, _ = fit.evaluate_with_center(center[None][:0], center,
                                               jax.random.fold_in(carry.key, 2),
                                               carry.fitness_state)
        return sign * jnp.asarray(value).astype(center.dtype)

    return value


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
    fitness_state: Any = ()


def init_carry(states, keys: Array, num_params: int, dtype, fitness_states=()) -> Carry:
    """The carry of R runs before their first update (``best_params`` NaN until a finite
    reward is seen)."""
    num_runs = keys.shape[0]
    return Carry(
        state=states,
        key=keys,
        best_reward=jnp.full((num_runs,), -jnp.inf, dtype),
        best_params=jnp.full((num_runs, num_params), jnp.nan, dtype),
        num_nonfinite=jnp.zeros((num_runs,), jnp.int32),
        fitness_state=fitness_states,
    )


class Tally(NamedTuple):
    """What a chunk sums over its updates, per run, apart from the carry: the sum of the
    updates' mean rewards and the centre reward at its first update. Separate scalars,
    each changed by an elementwise operation that fuses into the update's own kernels (one
    stacked array would cost a concatenate and a copy per update on a GPU)."""

    mean_sum: Array
    first_center: Array


def open_tally(carry: Carry) -> Tally:
    """A chunk's :class:`Tally` before its first update."""
    zero = jnp.zeros((), carry.best_reward.dtype)
    return Tally(zero, zero)


#: batches up to this size count their finite rewards by elementwise adds, larger ones
#: by a reduction
ADD_ROWS = 8


def finite_count(finite: Array) -> Array:
    """How many of ``finite`` are true (exact, in any order). For a small batch a sum of
    its entries read from the rewards themselves, so that every elementwise update of the
    tracking reads them: XLA then writes the best reward, the non-finite count and the
    mean sum in one kernel (from the reduction's count, two kernels on a GPU)."""
    if finite.shape[0] > ADD_ROWS:
        return finite.sum()
    dtype = jax.eval_shape(jnp.sum, finite).dtype
    count = finite[0].astype(dtype)
    for k in range(1, finite.shape[0]):
        count = count + finite[k].astype(dtype)
    return count


def track(carry: Carry, tally: Tally, state, fitness_state, key, population, rewards):
    """The next carry and tally after an update with ``rewards``: the best finite reward
    and its sample, the count of the others (in the carry), the mean of the finite rewards
    (summed in the tally)."""
    finite = jnp.isfinite(rewards)
    ranked = jnp.where(finite, rewards, -jnp.inf)
    i = jnp.argmax(ranked)
    # ``>`` implies ``any``; ``any`` is the test every ``Strategy.tell`` makes of the batch
    # (one op after XLA merges the two), read here so that XLA writes the tracking's
    # scalars in the kernel that writes the strategy's (one kernel less per update)
    better = jnp.any(finite) & (ranked[i] > carry.best_reward)
    # the best sample is read from the population as the fitness saw it: without the
    # barrier XLA recomputes the row from the means inside the tell's fusion, which then
    # cannot write the new means in place (one copy of the means per update on a GPU)
    population = jax.lax.optimization_barrier(population)
    count = finite_count(finite)
    mean = jnp.sum(jnp.where(finite, rewards, 0.0)) / jnp.maximum(count, 1)
    return carry._replace(
        state=state, key=key, fitness_state=fitness_state,
        best_reward=jnp.where(better, ranked[i], carry.best_reward),
        best_params=jnp.where(better, population[i], carry.best_params),
        num_nonfinite=carry.num_nonfinite + (rewards.shape[0] - count).astype(jnp.int32),
    ), tally._replace(mean_sum=tally.mean_sum + mean)


def make_chunk(strategy: Strategy, fitness_fn, sign: float, layout=None, unroll: int = 1,
               base: int = 1, longer: bool = False) -> Callable:
    """``chunk(carry, length) -> (carry, (mean reward, center value))`` for one run.

    ``fitness_fn`` of any kind (:mod:`jpgpe.loop.fitness`). The chunk runs ``base``
    updates in one ``lax.scan`` (``unroll`` per loop iteration) and, if ``longer``, one more
    where the traced ``length`` is ``base + 1`` (a schedule of chunks of two lengths, one
    program). The mean reward is the mean over its updates of each update's mean finite
    reward. The center value (a reward, uncounted) is that of the centre after the chunk
    (:func:`center_value`), or, where :func:`center_in_batch`, that of the centre before
    it, from the extra row of its first update (:func:`make_segment` shifts it back).
    """
    fit = fitness_fn if isinstance(fitness_fn, fitness.Fitness) else fitness.as_fitness(fitness_fn)
    in_batch = center_in_batch(fit, layout)
    step = update_with_fitness_state(strategy, fit, sign, layout, with_center=in_batch)
    value = center_value(strategy, fit, sign)

    def update(pair, j):
        carry, tally = pair
        key, key_ask = jax.random.split(carry.key)
        state, fitness_state, population, rewards, center = step(
            carry.state, carry.fitness_state, key_ask)
        carry, tally = track(carry, tally, state, fitness_state, key, population, rewards)
        if in_batch:
            tally = tally._replace(first_center=jnp.where(j == 0, center,
                                                          tally.first_center))
        return (carry, tally), None

    def chunk(carry: Carry, length):
        pair = (carry, open_tally(carry))
        pair, _ = jax.lax.scan(update, pair, jnp.arange(base) if in_batch else None,
                               length=base, unroll=unroll)
        if longer:
            pair = jax.lax.cond(length > base, lambda p: update(p, base)[0], lambda p: p, pair)
        carry, tally = pair
        return carry, (tally.mean_sum / length,
                       tally.first_center if in_batch else value(carry))

    return chunk


def make_segment(chunk: Callable, size: int, end_value: Callable | None = None) -> Callable:
    """``segment(carry, curves, start, lengths, last) -> (carry, curves)`` for one run.

    Runs the ``size`` chunks ``start .. start + size - 1`` of ``lengths`` updates (``start``,
    ``lengths`` and ``last`` traced, so one compilation serves every segment) in a
    ``lax.scan`` and writes their log points into columns ``start ..`` of ``curves``
    (:class:`results.Curves`). With ``end_value`` (a chunk that reports the centre before
    it), the centre value of point k is that of chunk k + 1, written by the segment that
    runs it; the last point's comes from ``end_value(carry)``, evaluated only where
    ``last`` (the call's last segment).
    """
    def body(carry, length):
        carry, (mean, center_value) = chunk(carry, length)
        return carry, jnp.stack([mean, center_value, carry.best_reward])  # one write, not 3

    def segment(carry: Carry, curves, start, lengths, last):
        carry, points = jax.lax.scan(body, carry, lengths, length=size)
        mean, center, best = points.T
        curves = results.write_points(curves, start, mean, center, best)
        if end_value is None:
            return carry, curves
        return carry, results.shift_centers(curves, start, center, jax.lax.cond(
            last, end_value, lambda c: jnp.full((), jnp.nan, best.dtype), carry), last)

    return segment
