"""The paper's controller for the pendulum (Sec. III-B): linear on three inputs, ``tanh``-squashed.

A policy is any function ``(params, obs) -> action``; this one reads the environment's
observation ``[qpos, qvel]`` and returns the normalised control, shape ``(1,)``::

    u = tanh(w0 * 1 + w1 * a + w2 * omega),   torque = u_max * u

Input conventions (they decide whether a 3-weight linear policy can balance at all, see
docs/research/pendulum.md):

* ``a`` is the hinge angle wrapped to (-pi, pi], measured from hanging down (0 = down,
  +-pi = upright) for ``angle_origin="down"`` (default) or from upright for ``"up"`` (the
  wrap then sits at the bottom), multiplied by ``angle_scale`` (default 1, radians).
  With the default, ``a`` jumps from +pi to -pi exactly at upright: with ``w1 > |w0|/pi``
  the policy switches torque direction there, which is what lets a linear policy balance.
* ``omega`` is the angular velocity in rad/s times ``velocity_scale`` (default 1).
"""
from __future__ import annotations

import functools
import math
from typing import Callable

import jax.numpy as jnp

from jpgpe.tasks.pendulum.physics import wrap_angle
from jpgpe.validation import one_of

ANGLE_ORIGINS = ("down", "up")

Policy = Callable  # (params, obs) -> action


def paper_controller(params, obs, *, angle_scale: float = 1.0, velocity_scale: float = 1.0,
                     angle_origin: str = "down"):
    """The normalised control ``(1,)`` of weights ``params = (w0, w1, w2)`` at ``obs``."""
    one_of("angle_origin", angle_origin, ANGLE_ORIGINS)
    qpos, qvel = obs[0], obs[1]
    offset = 0.0 if angle_origin == "down" else jnp.pi
    a = wrap_angle(qpos - offset) * angle_scale
    x = params[0] + params[1] * a + params[2] * (qvel * velocity_scale)
    return jnp.tanh(x)[None]


def make_paper_controller(angle_scale: float = 1.0, velocity_scale: float = 1.0,
                          angle_origin: str = "down") -> Policy:
    """:func:`paper_controller` with these input conventions, checked now.

    Returns a ``functools.partial``; its ``keywords`` are the conventions as used.
    """
    one_of("angle_origin", angle_origin, ANGLE_ORIGINS)
    scales = {"angle_scale": angle_scale, "velocity_scale": velocity_scale}
    for name, value in scales.items():
        try:
            scales[name] = float(value)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a real number, got {value!r}") from None
        if not math.isfinite(scales[name]):
            raise ValueError(f"{name} must be finite, got {value!r}")
    return functools.partial(paper_controller, angle_origin=angle_origin, **scales)
