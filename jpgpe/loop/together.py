"""``optimize_together``: several strategies' runs in one compiled loop, one fitness call
per update.

Each update asks every strategy (vmapped over its own runs), evaluates all their
populations in a single call of the fitness (vmapped over all runs at once) and tells each
strategy its share. Where a batch of rollouts costs about the same however few rows it has
(a GPU running short, latency-bound simulations), strategies compared on one task then
share each simulated step instead of taking turns. Every strategy's result is the one
``optimize`` returns for the same strategy, fitness, key and sizes: the same keys, samples
and updates.
"""
from __future__ import annotations

import functools
from typing import Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import platforms, validation
from . import checks, driver, fitness, programs, results, steps
from . import progress as progress_bar
from .optimize import first_carry


class Joint(NamedTuple):
    """The carries of all strategies (each batched over its runs)."""

    carries: tuple

    @property
    def best_reward(self) -> tuple:
        return tuple(c.best_reward for c in self.carries)


def _asker(strategy) -> Callable:
    """``ask(carries) -> (key, ask key, population, ask state)``, vmapped over runs."""
    def one(carry):
        key, key_ask = jax.random.split(carry.key)
        population, ask_state = strategy.ask(key_ask, carry.state)
        return key, key_ask, population, ask_state

    return jax.vmap(one)


def _teller(strategy, sign: float) -> Callable:
    """``tell(carry, tally, key, population, ask state, values) -> (carry, tally)``,
    vmapped (:func:`jpgpe.loop.steps.track`)."""
    def one(carry, tally, key, population, ask_state, values):
        rewards = sign * jnp.asarray(values).astype(population.dtype)
        state = strategy.tell(carry.state, ask_state, rewards)
        return steps.track(carry, tally, state, carry.fitness_state, key, population, rewards)

    return jax.vmap(one)


def _joint_chunk(strategies, fit: fitness.Fitness, sign: float, counts, unroll: int,
                 base: int, longer: bool):
    """``chunk(carries, length) -> (carries, [(mean, center values)] per strategy)``; the
    chunk's lengths as in :func:`jpgpe.loop.steps.make_chunk`."""
    asks = [_asker(s) for s in strategies]
    tells = [_teller(s, sign) for s in strategies]
    cuts = np.cumsum(counts)[:-1]

    def evaluate(rows, keys, fold):  # one run's rows with fold_in(key, fold), all runs
        return jax.vmap(lambda x, k: fit.evaluate(x, jax.random.fold_in(k, fold), ())[0])(
            rows, keys)

    open_tallies = jax.vmap(steps.open_tally)

    def update(pair, _):
        carries, tallies = pair
        asked = [ask(c) for ask, c in zip(asks, carries)]
        values = evaluate(jnp.concatenate([a[2] for a in asked]),
                          jnp.concatenate([a[1] for a in asked]), 1)
        out = [tell(c, t, a[0], a[2], a[3], v) for tell, c, t, a, v in
               zip(tells, carries, tallies, asked, jnp.split(values, cuts))]
        return (tuple(o[0] for o in out), tuple(o[1] for o in out)), None

    def chunk(carries, length):
        pair = (carries, tuple(open_tallies(c) for c in carries))
        pair, _ = jax.lax.scan(update, pair, None, length=base, unroll=unroll)
        if longer:
            pair = jax.lax.cond(length > base, lambda p: update(p, None)[0], lambda p: p, pair)
        carries, totals = pair[0], [t.mean_sum for t in pair[1]]
        centers = jnp.concatenate([jax.vmap(s.center)(c.state)[:, None]
                                   for s, c in zip(strategies, carries)])
        values = evaluate(centers, jnp.concatenate([c.key for c in carries]), 2)[:, 0]
        center_values = jnp.split(sign * values.astype(centers.dtype), cuts)
        return carries, [(t / length, v) for t, v in zip(totals, center_values)]

    return chunk


@functools.lru_cache(maxsize=programs.CACHE_SIZE)
def _segment_program(strategies: tuple, fitness_fn, sign: float, counts: tuple, unroll: int):
    """The compiled joint segment: ``size`` chunks from ``start`` (``base``, ``longer`` and
    ``size`` static, as in :class:`jpgpe.loop.programs.Programs`)."""
    fit = fitness.as_fitness(fitness_fn)
    write = jax.vmap(results.write_points, in_axes=(0, None, 1, 1, 1))

    def segment(base, longer, size, joint, curves, start, lengths, last):
        chunk = _joint_chunk(strategies, fit, sign, counts, unroll, base, longer)

        def body(carries, length):
            carries, logs = chunk(carries, length)
            return carries, [(m, v, c.best_reward) for (m, v), c in zip(logs, carries)]

        carries, points = jax.lax.scan(body, joint.carries, lengths, length=size)
        return Joint(carries), tuple(write(cv, start, *p) for cv, p in zip(curves, points))

    return programs.jit(segment, static_argnums=(0, 1, 2))


def _per_strategy(name: str, value, count: int) -> list:
    """``value`` given once for all strategies, or as a list or plain tuple of one per
    strategy (a named tuple, e.g. a hyperparameter set, is one value)."""
    if isinstance(value, (list, tuple)) and not hasattr(value, "_fields"):
        if len(value) != count:
            raise ValueError(f"{name}: expected one per strategy ({count}), got {len(value)}")
        return list(value)
    return [value] * count


def _check_alike(strategies) -> None:
    """Same population size, parameter count and dtype (one fitness call serves them)."""
    for attr in ("population_size", "num_params", "dtype"):
        seen = {getattr(s, attr) for s in strategies}
        if len(seen) > 1:
            raise ValueError(f"optimize_together needs strategies of one {attr}; got "
                             + ", ".join(f"{type(s).__name__}: {getattr(s, attr)}"
                                         for s in strategies))


@platforms.cpu_lowerings()
def optimize_together(strategies: Sequence, fitness_fn: Callable, keys, *,
                      num_evaluations: int, num_runs=1, maximize: bool = True,
                      hyperparams=None, num_log_points: int = 200, progress: bool = True,
                      unroll: int = 1, known_optimum=None) -> list[results.OptimizeResult]:
    """Run several strategies on one fitness in one compiled loop; one result each.

    ``strategies`` must share ``population_size``, ``num_params`` and dtype; the fitness is
    plain or keyed (a stateful fitness is refused). ``keys`` holds one key per strategy, each
    what ``optimize`` takes as ``key``; ``num_runs``, ``hyperparams`` and ``known_optimum``
    are one value for all or a sequence of one per strategy; the other arguments are
    ``optimize``'s. Result ``i`` equals ``optimize(strategies[i], fitness_fn, keys[i], ...)``
    with the same arguments (up to float rounding where XLA compiles the larger fitness
    batch differently). No checkpoints, sharding or warm starts: use ``optimize`` for those.
    """
    strategies = tuple(checks.check_strategy(s) for s in strategies)
    if not strategies:
        raise ValueError("optimize_together needs at least one strategy")
    _check_alike(strategies)
    count = len(strategies)
    if not isinstance(keys, (list, tuple)) or len(keys) != count:
        raise ValueError(f"keys: expected a sequence of {count} keys, one per strategy")
    runs = [validation.positive_int("num_runs", r) for r in _per_strategy("num_runs", num_runs,
                                                                           count)]
    num_evaluations = checks.check_budget(strategies[0], num_evaluations)
    num_log_points = validation.positive_int("num_log_points", num_log_points)
    unroll = validation.positive_int("unroll", unroll)
    sign = 1.0 if maximize else -1.0
    dtype = strategies[0].dtype
    schedule = checks.schedule(num_evaluations // strategies[0].population_size, num_log_points)

    progs, hps, carries = [], [], []
    for s, key, r, hp, opt in zip(strategies, keys, runs,
                                  _per_strategy("hyperparams", hyperparams, count),
                                  _per_strategy("known_optimum", known_optimum, count)):
        p = programs.programs(s, fitness_fn, sign, None, r, unroll)
        if p.fitness.kind == "stateful":
            raise TypeError("optimize_together takes a plain or keyed fitness; a stateful one "
                            "(evaluation state) needs optimize, one strategy at a time")
        if not p.checked:
            fitness.check(p.fitness, s.population_size, s.num_params, dtype)
            p.checked.append(True)
        hps.append(checks.with_known_optimum(s, checks.per_run_hyperparams(s, hp, r), opt, sign))
        carries.append(first_carry(p, s, key, r, hps[-1], len(schedule), None, sign)[0])
        progs.append(p)

    size = driver.segment_size(len(schedule))
    segment = functools.partial(_segment_program(strategies, fitness_fn, sign, tuple(runs),
                                                 unroll), *checks.chunk_shape(schedule), size)
    curves = tuple(results.empty_curves(r, len(schedule), dtype) for r in runs)
    evaluations = np.cumsum(np.asarray(schedule) * strategies[0].population_size)
    bar = progress_bar.Progress("+".join(type(s).__name__ for s in strategies), evaluations,
                                0, sign, progress)
    joint, curves, _ = driver.run_segments(
        segment, Joint(tuple(carries)), curves, schedule, size, 0,
        lambda seg: bar.advance(seg.stop, np.concatenate(
            [np.asarray(b) for b in seg.carry.best_reward])))
    bar.close()
    return [results.make_result(c, cv, evaluations, sign, s, hp, p.center(c.state))
            for s, c, cv, hp, p in zip(strategies, joint.carries, curves, hps, progs)]
