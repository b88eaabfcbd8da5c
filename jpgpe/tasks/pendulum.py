"""Under-powered pendulum swing-up and balance (paper Sec. III-B, Figs. 7/8), in MJX and in JAX.

The task: a single hinge pendulum starts at rest hanging down; a motor too weak to lift it
directly must pump energy with several swings, then hold the pole upright. Reward is 1 for
every time step whose (post-step) angle is within ``REWARD_ZONE`` = 0.14 rad of upright, so a
2000-step episode scores at most 2000. The controller is the paper's deterministic linear
policy on three inputs (bias, angle, angular velocity) squashed by ``tanh``::

    u = u_max * tanh(w0 * 1 + w1 * a + w2 * omega)

Input conventions (they decide whether a 3-weight linear policy can balance at all, see
experiments/PENDULUM_NOTES.md):

* ``a`` is the hinge angle wrapped to (-pi, pi], measured from hanging down (0 = down,
  +-pi = upright), multiplied by ``angle_scale`` (default 1, i.e. radians).
  Because of the wrap, ``a`` jumps from +pi to -pi exactly at upright: with ``w1 > |w0|/pi``
  the policy switches torque direction there, which is what lets a linear policy balance.
* ``omega`` is the angular velocity in rad/s times ``velocity_scale`` (default 1, unscaled).

Physics (both simulators): point-mass-like pole, 1 kg at 1 m (tiny inertia ``POLE_INERTIA``
about its centre of mass so MuJoCo has a valid body), g = 9.81 m/s^2, viscous joint damping
``damping`` (N m s/rad), dt = 0.01 s, MuJoCo's semi-implicit Euler integrator with implicit
damping, contacts and constraints disabled. One step, as MuJoCo does it (the damping force
is on the right-hand side *and* in the implicit mass term)::

    omega' = omega + dt * (u - b * omega - m g l sin(q)) / (I + dt * b);   q' = q + dt * omega'

Damping: default 0.01 (small). Beware that it changes the task a lot: with b <= 0.05 the
balancing optima are chaotic and narrower than 0.01 in weight space; b = 0.1 widens them so
much that PGPE and SyS-MPGPE both find them (experiments/PENDULUM_NOTES.md).

Simulators: ``"mjx"`` steps ``mujoco.mjx.step`` on the MJCF of :func:`make_mjcf`;
``"analytic"`` is the formula above in plain JAX (25-90x faster on a 2-core CPU). Both are
``vmap`` over controllers of ``lax.scan`` over steps (``scan_unroll`` steps per loop
iteration), jit-compiled once per batch shape.

MJX speed options (docs/PENDULUM_PERFORMANCE.md): float32 by default; contacts and
constraints are disabled, so ``mjx.forward`` skips collision, constraint assembly and the
solver. ``jacobian="sparse"`` makes MJX factor and solve the 1x1 mass matrix with
elementwise ops instead of a batched LAPACK/cuSOLVER Cholesky and two triangular solves per
step (same physics, equal up to float rounding; about 1.35-1.45x faster MJX rollouts on a
2-core CPU). The default ``"auto"`` (MuJoCo's default: dense in MJX for this model, except on
a TPU) keeps results bit-identical to earlier versions; since balancing trajectories are
chaotic, rounding-level changes do change individual balancing returns. MuJoCo C is
unaffected by either value.

Torque ratio ``r = u_max / (m g l)``: default 0.25. With full-torque energy pumping from rest
the pendulum then needs 3 direction reversals before it first enters the reward zone (the
paper's "at least 3 extra swings"; the standard task needs 1). 0.25 sits in the middle of the
band of ratios (about 0.225-0.295, frictionless) that give exactly 3, so the count does not
hinge on small damping or integration error, and it is well above sin(0.14) ~= 0.14, the
least torque that can hold the pole at the edge of the zone.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "Pendulum",
    "PENDULUM_INIT_INTERVAL",
    "NUM_PARAMS",
    "REWARD_ZONE",
    "MASS",
    "LENGTH",
    "GRAVITY",
    "POLE_INERTIA",
    "DEFAULT_TORQUE_RATIO",
    "DEFAULT_DAMPING",
    "DEFAULT_NUM_STEPS",
    "DEFAULT_DT",
    "wrap_angle",
    "distance_from_upright",
    "in_reward_zone",
    "make_mjcf",
    "energy_pumping_reversals",
]

PENDULUM_INIT_INTERVAL = (-20.0, 20.0)  # paper: starting search interval for every weight
NUM_PARAMS = 3  # bias, angle and angular-velocity weights
REWARD_ZONE = 0.14  # rad from upright (paper)
MASS = 1.0  # kg
LENGTH = 1.0  # m, hinge to point mass
GRAVITY = 9.81  # m/s^2
POLE_INERTIA = 1e-6  # kg m^2 about the mass's own centre (keeps the body valid for MuJoCo)
DEFAULT_TORQUE_RATIO = 0.25
DEFAULT_DAMPING = 0.01  # N m s / rad
DEFAULT_NUM_STEPS = 2000  # 20 s at dt = 0.01
DEFAULT_DT = 0.01

_SIMULATORS = ("mjx", "analytic")
_JACOBIANS = ("auto", "sparse", "dense")


def wrap_angle(x):
    """Wraps angles to (-pi, pi]."""
    x = jnp.asarray(x)
    two_pi = 2.0 * jnp.pi
    y = jnp.pi - jnp.mod(jnp.pi - x, two_pi)
    # jnp.mod can round up to exactly 2*pi for tiny negative arguments; map -pi back to +pi.
    return jnp.where(y <= -jnp.pi, y + two_pi, y)


def distance_from_upright(qpos):
    """|angle to upright| in [0, pi] for a hinge angle measured from hanging down."""
    return jnp.abs(wrap_angle(jnp.asarray(qpos) - jnp.pi))


def in_reward_zone(qpos):
    """True where the pole is strictly within REWARD_ZONE of upright (any number of turns)."""
    return distance_from_upright(qpos) < REWARD_ZONE


def make_mjcf(u_max: float, damping: float, dt: float, jacobian: str = "auto") -> str:
    """MJCF of the pendulum: hinge about y at the origin, point mass at (0, 0, -LENGTH).

    ``jacobian`` ("sparse", "dense" or "auto") is MuJoCo's option of that name; in MJX it
    picks the mass-matrix factorisation (see the module docstring).
    """
    u_max, damping, dt = float(u_max), float(damping), float(dt)  # repr of np.float64 is not XML
    if jacobian not in _JACOBIANS:
        raise ValueError(f"jacobian must be one of {_JACOBIANS}, got {jacobian!r}")
    return f"""
<mujoco model="underpowered_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{dt!r}" integrator="Euler" gravity="0 0 {-GRAVITY!r}" jacobian="{jacobian}">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <body name="pole" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0" damping="{damping!r}"/>
      <inertial pos="0 0 {-LENGTH!r}" mass="{MASS!r}"
                diaginertia="{POLE_INERTIA!r} {POLE_INERTIA!r} {POLE_INERTIA!r}"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="{u_max!r}" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""


def _cast_floats(tree, dtype):
    def cast(x):
        if isinstance(x, (jax.Array, np.ndarray, np.floating)) and jnp.issubdtype(
            x.dtype, jnp.floating
        ):
            return jnp.asarray(x, dtype)
        return x

    return jax.tree_util.tree_map(cast, tree)


@dataclasses.dataclass(frozen=True)
class Pendulum:
    """The pendulum task; ``rollout`` is a ready fitness function (reward is maximised).

    Args:
      torque_ratio: r = u_max / (m g l).
      damping: joint damping b in N m s/rad (integrated implicitly, as MuJoCo's Euler does).
      num_steps: steps per episode (return is at most num_steps).
      dt: time step in s.
      simulator: "mjx" (MuJoCo MJX ``mjx.step``) or "analytic" (the same equations in JAX).
      dtype: jnp.float32 or jnp.float64 (float64 needs ``jax_enable_x64``).
      angle_scale, velocity_scale: multipliers of the controller's angle and velocity inputs.
      angle_origin: "down" (paper-style default, 0 = hanging) or "up" (0 = upright; the
        wrap then sits at the bottom) for the controller's angle input only.
      scan_unroll: time steps per iteration of the scan's loop (``lax.scan(unroll=...)``);
        the same results, a speed knob only (fewer loop iterations, more fusion on a GPU).
        ``"auto"`` (default) picks per platform and batch at trace time, see
        :func:`auto_scan_unroll`.
      jacobian: MuJoCo's ``jacobian`` option ("auto", "sparse", "dense"); MJX only, speed
        only: "sparse" is the faster (see the module docstring).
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

    num_params = NUM_PARAMS
    init_interval = PENDULUM_INIT_INTERVAL

    def __post_init__(self):
        if self.simulator not in _SIMULATORS:
            raise ValueError(f"simulator must be one of {_SIMULATORS}, got {self.simulator!r}")
        if not (isinstance(self.num_steps, (int, np.integer)) and self.num_steps >= 1):
            raise ValueError(f"num_steps must be a positive int, got {self.num_steps!r}")
        for name in ("torque_ratio", "dt"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if not (np.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(f"damping must be >= 0, got {self.damping!r}")
        if self.angle_origin not in ("down", "up"):
            raise ValueError(f'angle_origin must be "down" or "up", got {self.angle_origin!r}')
        if self.scan_unroll != "auto":
            if not (isinstance(self.scan_unroll, (int, np.integer))
                    and not isinstance(self.scan_unroll, bool) and self.scan_unroll >= 1):
                raise ValueError(
                    f'scan_unroll must be a positive int or "auto", got {self.scan_unroll!r}')
            object.__setattr__(self, "scan_unroll", int(self.scan_unroll))
        if self.jacobian not in _JACOBIANS:
            raise ValueError(f"jacobian must be one of {_JACOBIANS}, got {self.jacobian!r}")
        for name in ("torque_ratio", "damping", "dt", "angle_scale", "velocity_scale"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "num_steps", int(self.num_steps))
        dtype = jnp.dtype(self.dtype)
        if dtype not in (jnp.dtype(jnp.float32), jnp.dtype(jnp.float64)):
            raise ValueError(f"dtype must be float32 or float64, got {dtype}")
        object.__setattr__(self, "dtype", dtype)

    # ---- constants -------------------------------------------------------------------------
    @property
    def u_max(self) -> float:
        """Motor torque limit in N m."""
        return self.torque_ratio * MASS * GRAVITY * LENGTH

    @property
    def inertia(self) -> float:
        """Moment of inertia about the hinge, kg m^2."""
        return MASS * LENGTH**2 + POLE_INERTIA

    @property
    def max_return(self) -> int:
        return int(self.num_steps)

    @property
    def mjcf(self) -> str:
        return make_mjcf(self.u_max, self.damping, self.dt, self.jacobian)

    def mj_model(self):
        """A fresh ``mujoco.MjModel`` of this pendulum (for the C simulator or a viewer)."""
        import mujoco

        return mujoco.MjModel.from_xml_string(self.mjcf)

    # ---- public entry points ---------------------------------------------------------------
    def rollout(self, params_batch) -> jax.Array:
        """Episode returns ``(P,)`` for a batch ``(P, 3)`` of controller weights (w0, w1, w2)."""
        params_batch = self._check_params(params_batch, batched=True)
        return self._rollout_jit(params_batch)

    __call__ = rollout

    def trajectory(self, params) -> dict:
        """One controller's episode: dict of ``(T,)`` arrays.

        Keys: ``time`` (s, after each step), ``qpos`` (unwrapped hinge angle, 0 = down),
        ``angle`` (qpos wrapped to (-pi, pi]), ``omega`` (rad/s), ``torque`` (N m applied during
        the step) and ``reward`` (0/1, from the post-step angle).
        """
        params = self._check_params(params, batched=False)
        return self._trajectory_jit(params)

    # ---- implementation --------------------------------------------------------------------
    def _check_params(self, params, batched: bool):
        if self.dtype == jnp.dtype(jnp.float64) and not jax.config.jax_enable_x64:
            raise ValueError(
                "Pendulum(dtype=float64) needs jax_enable_x64 "
                '(jax.config.update("jax_enable_x64", True))'
            )
        shape = tuple(np.shape(params))
        want = "(P, 3)" if batched else "(3,)"
        ok = (len(shape) == 2 and shape[1] == NUM_PARAMS) if batched else shape == (NUM_PARAMS,)
        if not ok:
            raise ValueError(f"params must have shape {want}, got {shape}")
        if batched and shape[0] == 0:
            raise ValueError("params batch is empty")
        return jnp.asarray(params, self.dtype)

    def _policy(self, w, qpos, qvel):
        offset = 0.0 if self.angle_origin == "down" else jnp.pi
        a = wrap_angle(qpos - offset) * self.angle_scale
        x = w[0] + w[1] * a + w[2] * (qvel * self.velocity_scale)
        return jnp.tanh(x)  # normalised control in (-1, 1); torque = u_max * ctrl

    @functools.cached_property
    def _mjx_model(self):
        from mujoco import mjx

        # Built once, as concrete arrays even when first touched inside someone's jit.
        with jax.ensure_compile_time_eval():
            return _cast_floats(mjx.put_model(self.mj_model()), self.dtype)

    def _make_step(self):
        """(w, state) -> (state, (ctrl, qpos, qvel)) for one time step of one controller."""
        if self.simulator == "analytic":
            dt = jnp.asarray(self.dt, self.dtype)
            b = jnp.asarray(self.damping, self.dtype)
            u_max = jnp.asarray(self.u_max, self.dtype)
            mgl = jnp.asarray(MASS * GRAVITY * LENGTH, self.dtype)
            # MuJoCo Euler with implicit damping: qacc = (M + dt b)^-1 qfrc_smooth, where
            # qfrc_smooth = actuator - gravity - b*qvel (the damping force is on the right too).
            inv_mass = 1.0 / jnp.asarray(self.inertia + self.dt * self.damping, self.dtype)

            def step(w, state):
                qpos, qvel = state
                ctrl = self._policy(w, qpos, qvel)
                qfrc = u_max * ctrl - mgl * jnp.sin(qpos) - b * qvel
                qvel = qvel + dt * (qfrc * inv_mass)
                qpos = qpos + dt * qvel  # semi-implicit: position uses the new velocity
                return (qpos, qvel), (ctrl, qpos, qvel)

            def init(w):
                zero = jnp.zeros((), self.dtype)
                return (zero, zero)

            return init, step

        from mujoco import mjx

        model = self._mjx_model

        def init(w):
            return _cast_floats(mjx.make_data(model), self.dtype)

        def step(w, data):
            ctrl = self._policy(w, data.qpos[0], data.qvel[0])
            data = mjx.step(model, data.replace(ctrl=ctrl[None]))
            data = _cast_floats(data, self.dtype)  # a no-op unless some leaf was promoted
            return data, (ctrl, data.qpos[0], data.qvel[0])

        return init, step

    def _episode(self, w, record: bool, unroll: int):
        init, step = self._make_step()
        zone = jnp.asarray(REWARD_ZONE, self.dtype)

        def body(carry, _):
            state, ret = carry
            state, (ctrl, qpos, qvel) = step(w, state)
            reward = (distance_from_upright(qpos) < zone).astype(self.dtype)
            out = (ctrl, qpos, qvel, reward) if record else None
            return (state, ret + reward), out

        carry0 = (init(w), jnp.zeros((), self.dtype))
        (_, ret), outs = jax.lax.scan(body, carry0, None, length=int(self.num_steps),
                                      unroll=unroll)
        return ret, outs

    def _per_platform(self, fn, batch: int, *args):
        """``fn(unroll, *args)`` with this task's unroll; ``"auto"`` decides per platform."""
        if self.scan_unroll != "auto":
            return fn(self.scan_unroll, *args)
        cpu, gpu = (auto_scan_unroll(self.simulator, batch, p) for p in ("cpu", "gpu"))
        if cpu == gpu:
            return fn(cpu, *args)
        return jax.lax.platform_dependent(*args, cpu=functools.partial(fn, cpu),
                                          default=functools.partial(fn, gpu))

    @functools.cached_property
    def _rollout_jit(self):
        def returns(unroll, ws):
            return jax.vmap(lambda w: self._episode(w, False, unroll)[0])(ws)

        return jax.jit(lambda ws: self._per_platform(returns, ws.shape[0], ws))

    @functools.cached_property
    def _trajectory_jit(self):
        def traj(unroll, w):
            _, (ctrl, qpos, qvel, reward) = self._episode(w, True, unroll)
            steps = jnp.arange(1, int(self.num_steps) + 1, dtype=self.dtype)
            return {
                "time": steps * jnp.asarray(self.dt, self.dtype),
                "qpos": qpos,
                "angle": wrap_angle(qpos),
                "omega": qvel,
                "torque": ctrl * jnp.asarray(self.u_max, self.dtype),
                "reward": reward,
            }

        return jax.jit(lambda w: self._per_platform(traj, 1, w))


#: GPU unroll of the analytic twin by batch (rollouts in one call, as the jit sees them):
#: the largest batch each value is used up to; the last row takes every larger batch. Measured
#: on an H100 and an H200 (docs/PENDULUM_PERFORMANCE.md §§ 8-9): a loop iteration costs ~8 us
#: however small the batch, so small batches want many steps per iteration; past the L2, long
#: unrolled chains spill and 4 is best.
GPU_TWIN_UNROLL = ((2**18, 16), (None, 4))


def auto_scan_unroll(simulator: str, batch: int, platform: str) -> int:
    """The ``scan_unroll`` that ``scan_unroll="auto"`` uses for a batch on a platform.

    CPU: 1 (on XLA:CPU unrolling made both simulators slower, §§ 5 and 9). GPU and other
    accelerators: the twin by :data:`GPU_TWIN_UNROLL`; MJX 1 (its step is many kernels of
    its own, and unrolling 4x gained 0-4 % on the H200, § 9).
    """
    if platform == "cpu" or simulator != "analytic":
        return 1
    for limit, unroll in GPU_TWIN_UNROLL[:-1]:
        if batch <= limit:
            return unroll
    return GPU_TWIN_UNROLL[-1][1]


def energy_pumping_reversals(
    torque_ratio: float = DEFAULT_TORQUE_RATIO,
    damping: float = DEFAULT_DAMPING,
    dt: float = DEFAULT_DT,
    max_steps: int = 100_000,
) -> int:
    """Velocity direction reversals a full-torque bang-bang pump needs before the reward zone.

    Torque = +u_max at rest (the initial push), else u_max * sign(omega); stepped with the
    analytic twin's equations in NumPy float64. Returns -1 if the zone is never reached.
    """
    u_max = torque_ratio * MASS * GRAVITY * LENGTH
    inertia = MASS * LENGTH**2 + POLE_INERTIA
    mgl = MASS * GRAVITY * LENGTH
    qpos = qvel = 0.0
    reversals = 0
    last_sign = 0.0
    for _ in range(max_steps):
        torque = u_max * (np.sign(qvel) if qvel != 0 else 1.0)
        qvel += dt * (torque - mgl * math.sin(qpos) - damping * qvel) / (inertia + dt * damping)
        qpos += dt * qvel
        s = float(np.sign(qvel))
        if s != 0 and last_sign != 0 and s != last_sign:
            reversals += 1
        if s != 0:
            last_sign = s
        if abs(math.remainder(qpos - math.pi, 2 * math.pi)) < REWARD_ZONE:
            return reversals
    return -1
