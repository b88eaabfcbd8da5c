"""Running mean and variance of observations, for observation normalisation.

Statistics are kept as :class:`RunningStats` ``(count, mean, var)``, ``var`` the
population variance (sum of squared deviations / count). Three pieces:

* :func:`accumulate`: Welford's one-pass update of an :class:`Accumulator` by one
  observation, inside an episode's scan, with a 0/1 weight (steps after the episode ended, or non-finite observations,
  count nothing);
* :func:`combine`: the statistics of many partial accumulations (episodes of a population)
  at once, ``n = sum n_i``, ``mean = sum n_i m_i / n``, ``M2 = sum (M2_i + n_i (m_i -
  mean)^2)``;
* :func:`merge`: two sets of statistics into one (Chan, Golub and LeVeque's pairwise
  formula), so the statistics after each update are those of every observation so far.

All are exact up to float rounding; ``count`` is a float of the observations' dtype.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

VAR_EPS = 1e-8


class RunningStats(NamedTuple):
    """Statistics of ``count`` observations: ``mean`` and population ``var``, each
    ``(obs_size,)``; ``count`` a scalar."""

    count: jax.Array
    mean: jax.Array
    var: jax.Array


class Accumulator(NamedTuple):
    """Welford's running sums inside one episode: ``count``, ``mean`` and ``m2`` (the sum
    of squared deviations from the mean)."""

    count: jax.Array
    mean: jax.Array
    m2: jax.Array


def empty(size: int, dtype) -> RunningStats:
    """The statistics of no observations (count 0, mean 0, var 0)."""
    zeros = jnp.zeros((size,), dtype)
    return RunningStats(jnp.zeros((), dtype), zeros, zeros)


def start(size: int, dtype) -> Accumulator:
    """An :class:`Accumulator` of no observations."""
    return Accumulator(*empty(size, dtype))


def accumulate(acc: Accumulator, x, weight) -> Accumulator:
    """Welford's update of ``acc`` by ``x`` when ``weight`` (bool), else ``acc``."""
    count, mean, m2 = acc
    w = jnp.asarray(weight, count.dtype)
    x = jnp.where(weight, x, mean)  # a skipped (maybe non-finite) x must not touch the sums
    count = count + w
    delta = x - mean
    mean = mean + w * delta / jnp.maximum(count, 1)
    return Accumulator(count, mean, m2 + w * delta * (x - mean))


def combine(acc: Accumulator) -> RunningStats:
    """One :class:`RunningStats` of accumulators batched over any leading axes."""
    size = acc.mean.shape[-1]
    counts = acc.count.reshape(-1)
    means, m2s = acc.mean.reshape(-1, size), acc.m2.reshape(-1, size)
    total = counts.sum()
    safe = jnp.maximum(total, 1)
    mean = (counts[:, None] * means).sum(axis=0) / safe
    m2 = (m2s + counts[:, None] * (means - mean) ** 2).sum(axis=0)
    return RunningStats(total, mean, m2 / safe)


def merge(a: RunningStats, b: RunningStats) -> RunningStats:
    """The statistics of the observations of ``a`` and of ``b`` together."""
    total = a.count + b.count
    safe = jnp.maximum(total, 1)
    frac = b.count / safe
    delta = b.mean - a.mean
    mean = a.mean + delta * frac
    m2 = a.var * a.count + b.var * b.count + delta**2 * a.count * frac
    return RunningStats(total, mean, m2 / safe)


def normalize(stats: RunningStats, obs, clip: float) -> jax.Array:
    """``(obs - mean) / sqrt(var + 1e-8)`` clipped to ``[-clip, clip]``; ``obs`` unchanged
    while ``stats`` has no observations."""
    z = (obs - stats.mean) / jnp.sqrt(stats.var + VAR_EPS)
    return jnp.where(stats.count > 0, jnp.clip(z, -clip, clip), obs)
