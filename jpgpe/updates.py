"""Applying a PGPE-family gradient estimate to the mixture: the step, the floors, π's simplex.

The estimate ĝ itself (Eq. 12-17) is computed by the strategy's estimator
(:mod:`jpgpe.strategies.symmetric`, :mod:`jpgpe.strategies.baseline`); this module
only turns it into a new mixture, in one of two equivalent ways:

Both take the paper's plain step, Δ = α ĝ with α_μ, α_σ, α_π (Eq. 12, 14-17):

* :func:`dense_update`: on every ``(K, n)`` entry; then σ and π are floored and every
  column of π renormalised.
* :func:`fused_update`: when each parameter moves exactly one component per update
  (symmetric sampling with one pair, or K = 1). The step and the floors run on those
  ``(1, n)`` entries only, which are then written into the ``(K, n)`` mixture; π is
  renormalised over every column. It gives the same mixture as :func:`dense_update`
  (``tests/test_updates.py``).

:func:`use_fused` says which one an update takes. Both share :func:`step` and
:func:`floor`, so each rule is written once.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from .distributions import Mixture

Array = jax.Array

#: the three groups of mixture parameters, in the order of the step sizes α_π, α_μ, α_σ
GROUPS = ("weights", "means", "stds")
#: floors that keep σ > 0 and π > 0 in floating point after every step
MIN_STD = 1e-8
MIN_WEIGHT = 1e-6


def tree_select(condition: Array, on_true, on_false):
    """``on_true`` where ``condition`` holds, else ``on_false``, leaf by leaf (equal structures)."""
    return jax.tree.map(lambda a, b: jnp.where(condition, a, b), on_true, on_false)


def as_groups(mixture: Mixture) -> dict:
    """The mixture as the ``{"weights", "means", "stds"}`` dict that the step sees."""
    return {"weights": mixture.weights, "means": mixture.means, "stds": mixture.stds}


def step(params: dict, updates: dict, lr: dict) -> dict:
    """``params + α · updates`` per group; an entry whose result overflowed keeps its value."""
    stepped = {k: params[k] + lr[k] * updates[k] for k in params}
    return {k: jnp.where(jnp.isfinite(v), v, params[k]) for k, v in stepped.items()}


def floor(params: dict) -> dict:
    """σ ≥ :data:`MIN_STD` and π ≥ :data:`MIN_WEIGHT` (π not yet renormalised)."""
    return {"weights": jnp.maximum(params["weights"], MIN_WEIGHT), "means": params["means"],
            "stds": jnp.maximum(params["stds"], MIN_STD)}


def use_fused(num_components: int, num_pairs: int) -> bool:
    """Whether a symmetric-pairs update can take :func:`fused_update`: one component per
    parameter moved (K = 1 or a single pair). Baseline samples move every component: they
    always take :func:`dense_update`."""
    return num_components == 1 or num_pairs == 1


def dense_update(mixture: Mixture, grads: dict, lr: dict, ok: Array) -> Mixture:
    """The plain step on every ``(K, n)`` entry, the floors, π renormalised.

    ``grads`` are ``(K, n)`` reward-gradient estimates per group; where ``ok`` is false the
    old mixture is returned.
    """
    p = floor(step(as_groups(mixture), grads, lr))
    new = Mixture(weights=p["weights"] / p["weights"].sum(-2, keepdims=True),
                  means=p["means"], stds=p["stds"])
    return tree_select(ok, new, mixture)


def fused_update(mixture: Mixture, entries: dict, grads: dict, mask: Array | None, lr: dict,
                 ok: Array) -> Mixture:
    """The plain step on the one moving entry per parameter, written into the mixture.

    Args:
      entries: the moving entries' current values per group, ``(1, n)`` each.
      grads: their reward-gradient estimates, ``(1, n)`` each.
      mask: ``(K, n)`` booleans marking the moving entries, or None when K = 1.
      ok: where false, the old mixture is returned.
    """
    new = tree_select(ok, floor(step(entries, grads, lr)), entries)
    if mask is None:  # K = 1: π stays 1
        return Mixture(weights=mixture.weights, means=new["means"], stds=new["stds"])
    # a masked select, not a scatter: XLA:CPU runs a vmapped scatter element by element
    put = lambda leaf, k: jnp.where(mask, new[k], leaf)  # noqa: E731
    weights = put(mixture.weights, "weights")
    weights = jnp.where(ok, jnp.maximum(weights, MIN_WEIGHT), weights)
    sums = jnp.where(ok, weights.sum(-2, keepdims=True), 1.0)
    return Mixture(weights=weights / sums, means=put(mixture.means, "means"),
                   stds=put(mixture.stds, "stds"))
