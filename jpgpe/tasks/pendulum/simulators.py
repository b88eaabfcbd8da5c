"""The pendulum's two simulators, behind one interface (paper Sec. III-B's dynamics).

A :class:`Simulator` is two pure functions of one pendulum (no batch axis; ``vmap`` them):

* ``init() -> physics``: the physics state at rest, hanging down;
* ``advance(physics, ctrl) -> physics``: one time step under the normalised control
  ``ctrl`` of shape ``(1,)`` (clipped to [-1, 1]; torque = u_max * ctrl).

Either physics state has MuJoCo's ``qpos`` (hinge angle, unwrapped, 0 = down) and ``qvel``
(angular velocity, rad/s), each of shape ``(1,)``.

Both simulators step the same equations, MuJoCo's semi-implicit Euler with the damping
force on the right-hand side *and* in the implicit mass term::

    omega' = omega + dt * (u - b * omega - m g l sin(q)) / (I + dt * b);   q' = q + dt * omega'

With Coulomb friction of bound F (an ODE joint motor of target velocity 0 and FMax = F;
MuJoCo's ``frictionloss``) the friction torque is the one that would stop the joint this
step, clipped to [-F, F] (:func:`coulomb_friction`), applied before the position step.

:func:`mjx` steps ``mujoco.mjx.step`` on the MJCF of :func:`~.mjcf.make_mjcf`
(physics = ``mjx.Data``); :func:`analytic` is that formula in plain JAX (physics =
:class:`JointState`). They agree to float rounding.
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jpgpe import imports
from jpgpe.tasks.pendulum.physics import GRAVITY_TORQUE, HINGE_INERTIA


class Simulator(NamedTuple):
    """``init`` and ``advance`` of one simulator (see the module docstring)."""

    init: Callable[[], Any]
    advance: Callable[[Any, jax.Array], Any]


class JointState(NamedTuple):
    """The analytic simulator's physics state: hinge angle and angular velocity as scalars
    (``qpos`` and ``qvel`` give them MuJoCo's ``(1,)`` shape)."""

    pos: jax.Array
    vel: jax.Array

    @property
    def qpos(self) -> jax.Array:
        return self.pos[..., None]

    @property
    def qvel(self) -> jax.Array:
        return self.vel[..., None]


def analytic(u_max: float, damping: float, dt: float, dtype, *, inertia: float = HINGE_INERTIA,
             gravity_torque: float = GRAVITY_TORQUE, coulomb: float = 0.0) -> Simulator:
    """The pendulum's equations of motion in plain JAX, in ``dtype`` (``inertia`` about the
    hinge, ``gravity_torque`` = m g l, Coulomb friction bound ``coulomb`` in N m)."""
    # Concrete arrays, even when first built inside someone's jit. Closed over, they enter
    # the scan's loop as operands, not literals of its body, which decides how XLA may fold
    # them (e.g. dt * (qfrc * inv_mass) into qfrc * (dt * inv_mass), one rounding fewer);
    # tests/test_pendulum.py pins the resulting float32 returns bit for bit.
    with jax.ensure_compile_time_eval():
        dt_, b, u_max_, mgl = (jnp.asarray(x, dtype) for x in (dt, damping, u_max,
                                                               gravity_torque))
        # MuJoCo Euler with implicit damping: qacc = (M + dt b)^-1 qfrc_smooth, where
        # qfrc_smooth = actuator - gravity - b qvel (the damping force is on the right too).
        inv_mass = 1.0 / jnp.asarray(inertia + dt * damping, dtype)
        friction = jnp.asarray(coulomb, dtype) if coulomb else None  # None: no friction ops

    def init():
        zero = jnp.zeros((), dtype)
        return JointState(zero, zero)

    def advance(physics, ctrl):
        u = jnp.clip(ctrl[0], -1.0, 1.0)  # the MJCF's ctrllimited range, as MuJoCo clamps it
        return JointState(*joint_step(physics.pos, physics.vel, u_max_ * u, dt_, mgl, b,
                                      inv_mass, friction))

    return Simulator(init, advance)


def joint_step(qpos, qvel, torque, dt, gravity_torque, damping, inv_mass, coulomb=None):
    """One semi-implicit Euler step of the hinge (module docstring): ``(qpos', qvel')``.

    ``inv_mass`` = 1 / (I + dt b); ``coulomb`` None skips the friction ops entirely (0 gives
    the same numbers through them).
    """
    qfrc = torque - gravity_torque * jnp.sin(qpos) - damping * qvel
    qvel = qvel + dt * (qfrc * inv_mass)
    if coulomb is not None:
        qvel = coulomb_friction(qvel, coulomb, dt, inv_mass)
    qpos = qpos + dt * qvel  # semi-implicit: the position step uses the new velocity
    return qpos, qvel


def coulomb_friction(qvel, coulomb, dt, inv_mass):
    """The velocity after Coulomb friction of bound ``coulomb`` acted for one step.

    The friction torque is the one that would bring ``qvel`` (the velocity the other forces
    give) to 0 this step, clipped to [-coulomb, coulomb]: 0 exactly when it suffices (the
    joint sticks), else ``qvel`` reduced by ``dt * coulomb * inv_mass`` towards 0.
    """
    stop = -qvel / (dt * inv_mass)
    slip = qvel + dt * (jnp.clip(stop, -coulomb, coulomb) * inv_mass)
    return jnp.where(jnp.abs(stop) <= coulomb, jnp.zeros_like(qvel), slip)


def mjx(mjcf: str, dtype) -> Simulator:
    """``mujoco.mjx.step`` on the model ``mjcf``, every float of model and data in ``dtype``."""
    import mujoco
    with imports.without_warp_notice():
        from mujoco import mjx as _mjx

    # Built once, as concrete arrays even when first touched inside someone's jit.
    with jax.ensure_compile_time_eval():
        model = _cast_floats(_mjx.put_model(mujoco.MjModel.from_xml_string(mjcf)), dtype)

    def init():
        return _cast_floats(_mjx.make_data(model), dtype)

    def advance(data, ctrl):
        data = _mjx.step(model, data.replace(ctrl=ctrl))
        return _cast_floats(data, dtype)  # a no-op unless some leaf was promoted

    return Simulator(init, advance)


def _cast_floats(tree, dtype):
    def cast(x):
        if isinstance(x, (jax.Array, np.ndarray, np.floating)) and jnp.issubdtype(
            x.dtype, jnp.floating
        ):
            return jnp.asarray(x, dtype)
        return x

    return jax.tree_util.tree_map(cast, tree)
