"""Many pendulums in one compiled rollout: the physical constants as traced values.

A :class:`Variant` holds everything that may differ between pendulums of one batch: pole
inertia and m g l, motor, viscous and Coulomb friction, the controller's input scales and
the episode length. Its leaves may be arrays with a batch axis, one variant per rollout, so
a single ``jit`` serves every variant of a shape group. :func:`returns` steps the analytic
twin's equations (:func:`~.simulators.joint_step`, Coulomb friction included) under the
paper's controller for ``max_steps`` steps and counts the reward of the first ``num_steps``
of each rollout.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jpgpe.tasks.pendulum.physics import (DEFAULT_DT, POLES, PYBRAIN_ANGLE_SCALE,
                                          PYBRAIN_VELOCITY_SCALE, REWARD_ZONE,
                                          distance_from_upright, wrap_angle)
from jpgpe.tasks.pendulum.simulators import joint_step

#: the controller's input scalings: (angle scale, velocity scale)
SCALINGS = {"raw": (1.0, 1.0), "pybrain": (PYBRAIN_ANGLE_SCALE, PYBRAIN_VELOCITY_SCALE)}


class Variant(NamedTuple):
    """One pendulum variant (scalars) or one per rollout (arrays of a common shape)."""

    inertia: object  # kg m^2 about the hinge
    gravity_torque: object  # m g l, N m
    u_max: object  # motor torque limit, N m
    damping: object  # viscous, N m s / rad
    coulomb: object  # Coulomb friction bound, N m
    angle_scale: object  # controller input a = wrap(q) * angle_scale
    velocity_scale: object  # controller input omega * velocity_scale
    num_steps: object  # steps whose reward counts


def make_variant(pole: str, u_max: float, *, damping: float = 0.0, coulomb: float = 0.0,
                 scaling: str = "raw", num_steps: int = 2000) -> Variant:
    """The :class:`Variant` of a pole of :data:`~.physics.POLES` and a scaling of
    :data:`SCALINGS`, as Python numbers."""
    p = POLES[pole]
    angle_scale, velocity_scale = SCALINGS[scaling]
    return Variant(p.inertia, p.gravity_torque, float(u_max), float(damping), float(coulomb),
                   angle_scale, velocity_scale, int(num_steps))


def stack(variants, dtype=jnp.float32) -> Variant:
    """A list of variants as one :class:`Variant` of ``(len,)`` arrays (``num_steps`` int32)."""
    cols = list(zip(*variants))
    return Variant(*(np.asarray(c, np.int32 if name == "num_steps" else dtype)
                     for name, c in zip(Variant._fields, cols)))


def returns(variant: Variant, params, max_steps: int, *, dt: float = DEFAULT_DT,
            unroll: int = 1):
    """``(returns, final qpos)`` of rollouts ``params`` ``(P, 3)`` of variants ``(P,)``.

    Every rollout starts at rest hanging down and runs ``max_steps`` steps (static; at least
    the largest ``num_steps``); its return counts the steps ``t < num_steps`` whose post-step
    angle is strictly within ``REWARD_ZONE`` of upright, and ``final qpos`` is the unwrapped
    angle after step ``num_steps``. The controller is the paper's,
    ``u_max * tanh(w0 + w1 * wrap(q) * angle_scale + w2 * omega * velocity_scale)``.
    """
    dtype = params.dtype
    v = Variant(*(jnp.asarray(x, jnp.int32 if name == "num_steps" else dtype)
                  for name, x in zip(Variant._fields, variant)))
    dt_ = jnp.asarray(dt, dtype)
    inv_mass = 1.0 / (v.inertia + dt_ * v.damping)
    w0, w1, w2 = params[:, 0], params[:, 1], params[:, 2]
    zone = jnp.asarray(REWARD_ZONE, dtype)

    def body(carry, t):
        qpos, qvel, ret, last = carry
        x = w0 + w1 * (wrap_angle(qpos) * v.angle_scale) + w2 * (qvel * v.velocity_scale)
        qpos, qvel = joint_step(qpos, qvel, v.u_max * jnp.tanh(x), dt_, v.gravity_torque,
                                v.damping, inv_mass, v.coulomb)
        counts = t < v.num_steps
        ret = ret + ((distance_from_upright(qpos) < zone) & counts).astype(dtype)
        last = jnp.where(t == v.num_steps - 1, qpos, last)
        return (qpos, qvel, ret, last), None

    zero = jnp.zeros(params.shape[:1], dtype)
    (_, _, ret, last), _ = jax.lax.scan(body, (zero, zero, zero, zero),
                                        jnp.arange(max_steps, dtype=jnp.int32),
                                        unroll=unroll)
    return ret, last


__all__ = ["Variant", "SCALINGS", "make_variant", "stack", "returns"]
