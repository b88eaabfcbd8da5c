"""The pendulum task (paper Sec. III-B, Figs. 7/8): the environment under the paper's controller.

``Pendulum(...).rollout`` is a fitness function ``(P, 3) -> (P,)`` for the search
strategies (reward is maximised): ``jit(vmap(episode))``, where an episode is a
``lax.scan`` of ``num_steps`` steps of :meth:`PendulumEnv.step` under
:func:`~.policy.paper_controller`.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jpgpe import platforms
from jpgpe.tasks.pendulum.env import PendulumEnv
from jpgpe.tasks.pendulum.physics import (DEFAULT_DAMPING, DEFAULT_DT, DEFAULT_NUM_STEPS,
                                          DEFAULT_TORQUE_RATIO, NUM_PARAMS,
                                          PENDULUM_INIT_INTERVAL, PYBRAIN_ANGLE_SCALE,
                                          PYBRAIN_COULOMB, PYBRAIN_NUM_STEPS, PYBRAIN_POLE,
                                          PYBRAIN_U_MAX, PYBRAIN_VELOCITY_SCALE, wrap_angle)
from jpgpe.tasks.pendulum.policy import make_paper_controller
from jpgpe.tasks.pendulum.rollout import episode, rollout_returns, rollout_steps
from jpgpe.validation import positive_int


@dataclasses.dataclass(frozen=True)
class Pendulum:
    """The pendulum task; ``rollout`` is a ready fitness function (reward is maximised).

    Args:
      torque_ratio, damping, dt, simulator, dtype, jacobian, pole, coulomb: the
        environment's, see :class:`~.env.PendulumEnv` (``simulator`` "mjx" or "analytic").
      num_steps: steps per episode (return is at most num_steps).
      angle_scale, velocity_scale, angle_origin: the controller's input conventions, see
        :mod:`~.policy`.
      scan_unroll: time steps per iteration of the scan's loop (``lax.scan(unroll=...)``):
        the same results for every value, a speed knob only. ``"auto"`` (default) leaves
        the choice, per platform and batch, to :func:`jpgpe.platforms.scan_unroll`.

    Attributes ``env`` (the :class:`~.env.PendulumEnv`) and ``policy`` (the controller,
    ``(params, obs) -> action``) are the two halves a rollout combines.
    """

    torque_ratio: float = DEFAULT_TORQUE_RATIO
    damping: float = DEFAULT_DAMPING
    num_steps: int = DEFAULT_NUM_STEPS
    dt: float = DEFAULT_DT
    simulator: str = "mjx"
    dtype: Any = jnp.float32
    angle_scale: float = 1.0
    velocity_scale: float = 1.0
    angle_origin: str = "down"
    scan_unroll: int | str = "auto"
    jacobian: str = "auto"
    pole: str = "point"
    coulomb: float = 0.0
    env: PendulumEnv = dataclasses.field(init=False, repr=False, compare=False)
    policy: Any = dataclasses.field(init=False, repr=False, compare=False)

    num_params = NUM_PARAMS
    init_interval = PENDULUM_INIT_INTERVAL

    def __post_init__(self):
        env = PendulumEnv(self.torque_ratio, self.damping, self.dt, self.simulator,
                          self.dtype, self.jacobian, pole=self.pole, coulomb=self.coulomb)
        policy = make_paper_controller(self.angle_scale, self.velocity_scale,
                                       self.angle_origin)
        settings = {name: getattr(env, name) for name in ("torque_ratio", "damping", "dt",
                                                          "dtype", "coulomb")}
        settings.update(policy.keywords, num_steps=positive_int("num_steps", self.num_steps))
        if self.scan_unroll != "auto":
            settings["scan_unroll"] = positive_int('scan_unroll (or "auto")', self.scan_unroll)
        settings.update(env=env, policy=policy)
        for name, value in settings.items():
            object.__setattr__(self, name, value)

    # ---- constants -------------------------------------------------------------------------
    @property
    def u_max(self) -> float:
        """Motor torque limit in N m."""
        return self.env.u_max

    @property
    def inertia(self) -> float:
        """Moment of inertia about the hinge, kg m^2."""
        return self.env.inertia

    @property
    def max_return(self) -> int:
        return int(self.num_steps)

    @property
    def mjcf(self) -> str:
        return self.env.mjcf

    def mj_model(self):
        """A fresh ``mujoco.MjModel`` of this pendulum (for the C simulator or a viewer)."""
        return self.env.mj_model()

    # ---- public entry points ---------------------------------------------------------------
    def rollout(self, params_batch) -> jax.Array:
        """Episode returns ``(P,)`` for a batch ``(P, 3)`` of controller weights (w0, w1, w2)."""
        return self._rollout_jit(self._check_params(params_batch, batched=True))

    __call__ = rollout

    def trajectory(self, params) -> dict:
        """One controller's episode: dict of ``(T,)`` arrays.

        Keys: ``time`` (s, after each step), ``qpos`` (unwrapped hinge angle, 0 = down),
        ``angle`` (qpos wrapped to (-pi, pi]), ``omega`` (rad/s), ``torque`` (N m applied during
        the step) and ``reward`` (0/1, from the post-step angle).
        """
        return self._trajectory_jit(self._check_params(params, batched=False))

    def trajectories(self, params_batch) -> dict:
        """:meth:`trajectory` of every row of a batch ``(P, 3)``: dict of ``(P, T)`` arrays."""
        return self._trajectories_jit(self._check_params(params_batch, batched=True))

    # ---- implementation --------------------------------------------------------------------
    def _check_params(self, params, batched: bool):
        self.env.check_dtype_enabled()
        shape = tuple(np.shape(params))
        want = "(P, 3)" if batched else "(3,)"
        ok = (len(shape) == 2 and shape[1] == NUM_PARAMS) if batched else shape == (NUM_PARAMS,)
        if not ok:
            raise ValueError(f"params must have shape {want}, got {shape}")
        if batched and shape[0] == 0:
            raise ValueError("params batch is empty")
        return jnp.asarray(params, self.dtype)

    def _unrolled(self, fn, batch: int, *args):
        """``fn(unroll, *args)`` with this task's ``scan_unroll``, ``"auto"`` by jpgpe.platforms."""
        if self.scan_unroll == "auto":
            return platforms.scan_unroll(fn, self.simulator, batch, *args)
        return fn(self.scan_unroll, *args)

    def _returns(self, unroll: int, params_batch):
        return rollout_returns(self.env, self.policy, params_batch, self.num_steps,
                               unroll=unroll)

    def _episode_record(self, unroll: int, params):
        steps = episode(self.env, self.policy, params, self.num_steps, unroll=unroll,
                        record=True)[1]
        return self._as_trajectory(steps)

    def _batch_record(self, unroll: int, params_batch):
        steps = rollout_steps(self.env, self.policy, params_batch, self.num_steps,
                              unroll=unroll)[1]
        return self._as_trajectory(steps)

    def _as_trajectory(self, steps) -> dict:
        action, obs, reward, _ = steps
        qpos = obs[..., 0]
        time = jnp.arange(1, self.num_steps + 1, dtype=self.dtype) * jnp.asarray(self.dt,
                                                                                  self.dtype)
        return {
            "time": jnp.broadcast_to(time, qpos.shape),
            "qpos": qpos,
            "angle": wrap_angle(qpos),
            "omega": obs[..., 1],
            "torque": self.env.torque(action[..., 0]),
            "reward": reward,
        }

    @functools.cached_property
    def _rollout_jit(self):
        return jax.jit(lambda ws: self._unrolled(self._returns, ws.shape[0], ws))

    @functools.cached_property
    def _trajectory_jit(self):
        # Kept for callers that vmap it; ``trajectories`` is the public batched form.
        return jax.jit(lambda w: self._unrolled(self._episode_record, 1, w))

    @functools.cached_property
    def _trajectories_jit(self):
        return jax.jit(lambda ws: self._unrolled(self._batch_record, ws.shape[0], ws))


def pybrain_pendulum(**overrides) -> Pendulum:
    """The PyBrain variant of the task (docs/research/fig7_map.md): PyBrain's
    box pole, Coulomb friction 0.05 N m, motor ``PYBRAIN_U_MAX``, inputs a/pi and omega/20,
    1001 steps, no viscous damping; ``overrides`` go to :class:`Pendulum`."""
    settings = dict(pole="pybrain", torque_ratio=PYBRAIN_U_MAX / PYBRAIN_POLE.gravity_torque,
                    damping=0.0, coulomb=PYBRAIN_COULOMB, num_steps=PYBRAIN_NUM_STEPS,
                    angle_scale=PYBRAIN_ANGLE_SCALE, velocity_scale=PYBRAIN_VELOCITY_SCALE)
    return Pendulum(**{**settings, **overrides})
