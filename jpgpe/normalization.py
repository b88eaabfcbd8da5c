"""Baselines, reward normalisation (Sec. II-G) and the non-finite reward policy.

Non-finite reward policy (every strategy's ``tell`` applies it):
  a NaN or ±inf reward is replaced by the lowest *finite* reward of the same batch, so a
  broken evaluation counts as the worst sample seen in that update and never reaches the
  state. If no reward of a batch is finite, ``tell`` leaves the state unchanged.
  :func:`jpgpe.optimize` counts such rewards per run (``OptimizeResult.num_nonfinite``).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array


class Batch(NamedTuple):
    """One update's rewards under the non-finite policy, with the statistics the updates
    read: the largest and the mean of the cleaned rewards."""

    rewards: Array
    any_finite: Array
    max: Array
    mean: Array


def clean_batch(rewards: Array) -> Batch:
    """Apply the non-finite policy to a ``(P,)`` batch and take its statistics.

    Every reduction reads the raw rewards (none reads the cleaned ones, which depend on a
    reduction), so that XLA computes them in one pass: a GPU runs one reduction kernel
    where reducing the cleaned rewards again ran a second. The statistics equal those of
    the cleaned batch: its largest entry is the largest finite reward (a replaced entry
    is the smallest), its sum the finite rewards' sum plus one smallest per replaced one.
    """
    finite = jnp.isfinite(rewards)
    any_finite = jnp.any(finite)
    fill = jnp.where(any_finite, jnp.min(jnp.where(finite, rewards, jnp.inf)), 0.0)
    clean = jnp.where(finite, rewards, fill)
    largest = jnp.where(any_finite, jnp.max(jnp.where(finite, rewards, -jnp.inf)), 0.0)
    total = jnp.sum(jnp.where(finite, rewards, 0.0))
    replaced = rewards.shape[0] - jnp.sum(finite)
    total = jnp.where(replaced == 0, total, total + replaced.astype(rewards.dtype) * fill)
    return Batch(clean, any_finite, largest, total / rewards.shape[0])


def reference_maximum(max_reward: Array, best_seen: Array) -> Array:
    """m of Sec. II-G: the known maximum reward, or (when ``max_reward`` is NaN) the best seen.

    ``best_seen`` must already include the current batch, as in the original author's code,
    so that m >= every reward used in the update.
    """
    return jnp.where(jnp.isnan(max_reward), best_seen, max_reward)


def safe_ratio(numerator: Array, denominator: Array) -> Array:
    """numerator / denominator, or 0 where the denominator is not positive."""
    ok = denominator > 0
    return jnp.where(ok, numerator / jnp.where(ok, denominator, 1.0), 0.0)


def symmetric_factors(r_plus, r_minus, baseline, m, min_factor):
    """Per-pair reward factors of the symmetric updates, normalised (Eq. 16).

    Returns ``(f_mu, f_spread)``:
      f_mu     = (r⁺ − r⁻)/(2m − r⁺ − r⁻),
      f_spread = ((r⁺ + r⁻)/2 − b)/(m − b), floored at ``min_factor``;
    each 0 where its denominator is not positive.
    """
    f_mu = safe_ratio(r_plus - r_minus, 2.0 * m - r_plus - r_minus)
    f_spread = safe_ratio(0.5 * (r_plus + r_minus) - baseline, m - baseline)
    return f_mu, jnp.maximum(f_spread, min_factor)


def baseline_factor(rewards, baseline, m, min_factor):
    """Per-sample factor of the baseline updates, normalised: (r − b)/(m − b) (Eq. 17),
    floored at ``min_factor``."""
    return jnp.maximum(safe_ratio(rewards - baseline, m - baseline), min_factor)


def moving_average(baseline: Array, value: Array, decay: Array) -> Array:
    """b ← decay·b + (1 − decay)·value (the baseline of Sec. II-E)."""
    return decay * baseline + (1.0 - decay) * value
