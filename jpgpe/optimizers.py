"""Optax transformations for the estimated search gradients.

Convention: a strategy hands the optax transformation the *negated* reward-gradient
estimate (a loss gradient, as optax expects) and scales the transformation's output by the
per-group learning rates α_μ, α_σ, α_π, which are traced hyperparameters. Hence any optax
transformation with a unit learning rate is a drop-in choice:

* :func:`paper_step` (the default, ``optax.sgd(1.0)``) is the paper's plain step, Δ = α · ĝ;
* ``optax.adam(1.0)`` gives Adam with step sizes α_μ, α_σ, α_π;
* :func:`clipup` gives ClipUp (Toklu et al., 2020), its speed limit in units of α.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from . import validation


#: the paper's plain step as an optax transformation (one shared instance, see is_plain_step)
_PLAIN_STEP = optax.sgd(1.0)


def paper_step() -> optax.GradientTransformation:
    """The paper's plain gradient step (Eq. 12, 14-17): the update is α times the estimate.

    Strategies given this transformation (their default) may apply it with the fused kernel
    of :mod:`jpgpe.kernels`; any other transformation, ``optax.sgd(1.0)`` included, takes
    the dense path, which gives the same mixture.
    """
    return _PLAIN_STEP


def is_plain_step(optimizer) -> bool:
    """Whether ``optimizer`` is :func:`paper_step`'s transformation."""
    return optimizer is _PLAIN_STEP


class ClipUpState(NamedTuple):
    velocity: optax.Updates


def clipup(max_speed: float = 2.0, momentum: float = 0.9) -> optax.GradientTransformation:
    """ClipUp: normalised-gradient steps with heavy-ball momentum and a speed limit.

    With g the loss gradient handed in (the negated reward-gradient estimate),
    velocity ← momentum · velocity − g/‖g‖, rescaled so ‖velocity‖ <= max_speed, and the
    update (added to the parameters, as in optax) is the velocity. The norm is taken over the whole
    pytree given (μ, σ and π together). Because strategies multiply the update by the
    learning rate, the effective step is α and the effective speed limit α · max_speed.

    Args:
      max_speed: the speed limit, in units of the learning rate (> 0).
      momentum: heavy-ball coefficient in [0, 1).
    """
    validation.positive("max_speed", max_speed)
    validation.in_unit_interval("momentum", momentum)

    def tree_norm(tree):
        return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))

    def init(params):
        return ClipUpState(jax.tree.map(jnp.zeros_like, params))

    def update(grads, state, params=None):
        del params
        norm = tree_norm(grads)
        unit = jax.tree.map(lambda g: g / jnp.where(norm > 0, norm, 1.0), grads)
        velocity = jax.tree.map(lambda v, g: momentum * v - g, state.velocity, unit)
        speed = tree_norm(velocity)
        scale = jnp.minimum(1.0, max_speed / jnp.where(speed > 0, speed, 1.0))
        velocity = jax.tree.map(lambda v: v * scale, velocity)
        return velocity, ClipUpState(velocity)

    return optax.GradientTransformation(init, update)
