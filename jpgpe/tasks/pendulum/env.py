"""The pendulum swing-up environment (paper Sec. III-B) with the MJX / Brax / Playground API.

``reset(key) -> state`` and ``step(state, action) -> state`` are pure functions of one
environment (``vmap`` them over a batch); ``state`` is an :class:`EnvState` pytree.

* action: the normalised motor control, shape ``(1,)`` (a scalar is accepted), clipped to
  [-1, 1]; the torque is ``u_max * action``.
* observation: ``[qpos, qvel]``, shape ``(2,)``: the raw hinge angle (unwrapped, 0 =
  hanging down, counting full turns) and the angular velocity in rad/s. This is exactly
  what the paper's controller reads (:mod:`.policy` wraps and scales it itself), so
  driving the environment with it reproduces the task's returns bit for bit; other
  policies may want ``sin``/``cos`` features of ``qpos`` instead. Since the observation
  is the joint state, ``state.obs`` is a view of ``state.data`` computed on access (not a
  field of its own), so a scan over steps carries the joint state once.
* reward: 1 when the post-step angle is strictly within ``REWARD_ZONE`` of upright, else 0.
* done: always 0; the pendulum never terminates. The episode length belongs to whoever
  runs the episode (as Brax's ``EpisodeWrapper`` or Playground's ``episode_length``).

The episode starts at rest hanging down, whatever the key.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jpgpe.tasks.pendulum import simulators
from jpgpe.tasks.pendulum.mjcf import JACOBIANS, make_mjcf
from jpgpe.tasks.pendulum.physics import (DEFAULT_DAMPING, DEFAULT_DT, DEFAULT_TORQUE_RATIO,
                                          POLES, REWARD_ZONE, distance_from_upright,
                                          torque_limit)
from jpgpe.validation import non_negative, one_of, positive

SIMULATORS = ("mjx", "analytic")
DTYPES = (jnp.dtype(jnp.float32), jnp.dtype(jnp.float64))


class EnvState(NamedTuple):
    """One environment's state after ``reset`` or ``step`` (batched: every leaf leads with
    the batch axes)."""

    data: Any  # the simulator's physics state, mjx.Data or simulators.JointState
    reward: jax.Array  # () 0/1, from the post-step angle (0 after reset)
    done: jax.Array  # () always 0

    @property
    def obs(self) -> jax.Array:
        """``[qpos, qvel]``, shape ``(..., 2)``."""
        return jnp.concatenate([self.data.qpos, self.data.qvel], axis=-1)


@dataclasses.dataclass(frozen=True)
class PendulumEnv:
    """The under-powered pendulum as an environment.

    Args:
      torque_ratio: r = u_max / (m g l).
      damping: joint damping b in N m s/rad (integrated implicitly, as MuJoCo's Euler does).
      dt: time step in s.
      simulator: "mjx" (MuJoCo MJX ``mjx.step``) or "analytic" (the same equations in JAX).
      dtype: jnp.float32 or jnp.float64 (float64 needs ``jax_enable_x64``).
      jacobian: MuJoCo's ``jacobian`` option ("auto", "sparse", "dense"); MJX only, it
        changes the speed and float rounding, not the physics (see :func:`make_mjcf`).
      pole: "point" (1 kg at 1 m, the default) or "pybrain" (PyBrain's box pole), see
        :data:`~.physics.POLES`; ``torque_ratio`` is relative to its m g l.
      coulomb: Coulomb (dry) joint friction bound in N m (MuJoCo ``frictionloss``; the
        analytic twin's closed form, :func:`~.simulators.coulomb_friction`).
    """

    torque_ratio: float = DEFAULT_TORQUE_RATIO
    damping: float = DEFAULT_DAMPING
    dt: float = DEFAULT_DT
    simulator: str = "mjx"
    dtype: Any = jnp.float32
    jacobian: str = "auto"
    pole: str = "point"
    coulomb: float = 0.0

    observation_size = 2
    action_size = 1

    def __post_init__(self):
        one_of("simulator", self.simulator, SIMULATORS)
        one_of("jacobian", self.jacobian, JACOBIANS)
        one_of("pole", self.pole, tuple(POLES))
        positive("torque_ratio", self.torque_ratio)
        positive("dt", self.dt)
        non_negative("damping", self.damping)
        non_negative("coulomb", self.coulomb)
        for name in ("torque_ratio", "damping", "dt", "coulomb"):
            object.__setattr__(self, name, float(getattr(self, name)))
        dtype = jnp.dtype(self.dtype)
        if dtype not in DTYPES:
            raise ValueError(f"dtype must be float32 or float64, got {dtype}")
        object.__setattr__(self, "dtype", dtype)

    @property
    def u_max(self) -> float:
        """Motor torque limit in N m."""
        if self.pole == "point":
            return torque_limit(self.torque_ratio)
        return self.torque_ratio * POLES[self.pole].gravity_torque

    @property
    def inertia(self) -> float:
        """Moment of inertia about the hinge, kg m^2."""
        return POLES[self.pole].inertia

    @property
    def mjcf(self) -> str:
        return make_mjcf(self.u_max, self.damping, self.dt, self.jacobian,
                         pole=POLES[self.pole], frictionloss=self.coulomb)

    def mj_model(self):
        """A fresh ``mujoco.MjModel`` of this pendulum (for the C simulator or a viewer)."""
        import mujoco

        return mujoco.MjModel.from_xml_string(self.mjcf)

    @functools.cached_property
    def backend(self) -> simulators.Simulator:
        """The :class:`~.simulators.Simulator` that ``simulator`` names (built on first use)."""
        if self.simulator == "analytic":
            pole = POLES[self.pole]
            return simulators.analytic(self.u_max, self.damping, self.dt, self.dtype,
                                       inertia=pole.inertia,
                                       gravity_torque=pole.gravity_torque,
                                       coulomb=self.coulomb)
        return simulators.mjx(self.mjcf, self.dtype)

    def check_dtype_enabled(self):
        """Raise if ``dtype`` is float64 while JAX is limited to 32 bits."""
        if self.dtype == jnp.dtype(jnp.float64) and not jax.config.jax_enable_x64:
            raise ValueError(
                "dtype float64 needs jax_enable_x64 "
                '(jax.config.update("jax_enable_x64", True))'
            )

    def reset(self, key) -> EnvState:
        """The state at rest hanging down (``key`` is unused: the start is deterministic)."""
        del key
        self.check_dtype_enabled()
        zero = jnp.zeros((), self.dtype)
        return EnvState(self.backend.init(), zero, zero)

    def step(self, state: EnvState, action) -> EnvState:
        """Advance one ``dt`` under ``action``; the reward is that of the post-step angle."""
        ctrl = jnp.reshape(jnp.asarray(action, self.dtype), (self.action_size,))
        data = self.backend.advance(state.data, ctrl)
        zone = jnp.asarray(REWARD_ZONE, self.dtype)
        reward = (distance_from_upright(data.qpos[0]) < zone).astype(self.dtype)
        return EnvState(data, reward, state.done)

    def torque(self, action):
        """Torque in N m that ``action`` applies (after the control limit)."""
        return jnp.asarray(self.u_max, self.dtype) * jnp.clip(action, -1.0, 1.0)
