"""The pendulum's physical constants, the angle convention and the reward zone (Sec. III-B).

Angles are hinge angles measured from hanging down (0 = down, +-pi = upright), unwrapped
(``qpos`` keeps counting full turns). The reward zone is the paper's: strictly within
``REWARD_ZONE`` rad of upright, any number of turns.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

PENDULUM_INIT_INTERVAL = (-20.0, 20.0)  # paper: starting search interval for every weight
NUM_PARAMS = 3  # bias, angle and angular-velocity weights
REWARD_ZONE = 0.14  # rad from upright (paper)
MASS = 1.0  # kg
LENGTH = 1.0  # m, hinge to point mass
GRAVITY = 9.81  # m/s^2
POLE_INERTIA = 1e-6  # kg m^2 about the mass's own centre (keeps the body valid for MuJoCo)
HINGE_INERTIA = MASS * LENGTH**2 + POLE_INERTIA  # kg m^2 about the hinge
GRAVITY_TORQUE = MASS * GRAVITY * LENGTH  # m g l: gravity's torque with the pole horizontal
DEFAULT_TORQUE_RATIO = 0.25
DEFAULT_DAMPING = 0.01  # N m s / rad
DEFAULT_NUM_STEPS = 2000  # 20 s at dt = 0.01
DEFAULT_DT = 0.01


class Pole(NamedTuple):
    """A pole's mass properties: mass (kg), hinge-to-centre-of-mass length (m), and its
    moment of inertia about the centre of mass (kg m^2, about the hinge axis; MuJoCo's
    ``diaginertia`` takes it for all three axes, which only the hinge axis feels)."""

    mass: float
    length: float
    com_inertia: float

    @property
    def inertia(self) -> float:
        """Moment of inertia about the hinge, kg m^2 (parallel-axis theorem)."""
        return self.com_inertia + self.mass * self.length**2

    @property
    def gravity_torque(self) -> float:
        """m g l: gravity's torque with the pole horizontal, N m."""
        return self.mass * GRAVITY * self.length


#: the project's pole (point-mass-like, 1 kg at 1 m)
POINT_POLE = Pole(MASS, LENGTH, POLE_INERTIA)
#: PyBrain's ODE "acrobot" pole (acrobot.xode): a box 0.2 x 2 x 0.2 of density 1 (0.08 kg),
#: pivot at one end; I_com = m (2^2 + 0.2^2) / 12 about the hinge axis
PYBRAIN_POLE = Pole(0.08, 1.0, 0.08 * (2.0**2 + 0.2**2) / 12.0)
POLES = {"point": POINT_POLE, "pybrain": PYBRAIN_POLE}
#: PyBrain's hinge motor: target velocity 0, FMax 0.05 N m (Coulomb friction)
PYBRAIN_COULOMB = 0.05
#: PyBrain's input scaling (sensor_limits [(-pi, pi), (-20, 20)]) and episode length
PYBRAIN_ANGLE_SCALE = 1.0 / math.pi
PYBRAIN_VELOCITY_SCALE = 1.0 / 20.0
PYBRAIN_NUM_STEPS = 1001
#: the motor of the PyBrain pole with Coulomb 0.05 N m: the midpoint (rounded to 1 mN m) of
#: the band [0.22579, 0.28028] N m where bang-bang pumping needs exactly 3 reversals
PYBRAIN_U_MAX = 0.253


def torque_limit(torque_ratio: float) -> float:
    """Motor torque limit u_max = r m g l in N m for the torque ratio r."""
    return torque_ratio * MASS * GRAVITY * LENGTH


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


def energy_pumping_reversals(
    torque_ratio: float = DEFAULT_TORQUE_RATIO,
    damping: float = DEFAULT_DAMPING,
    dt: float = DEFAULT_DT,
    max_steps: int = 100_000,
) -> int:
    """Velocity direction reversals a full-torque bang-bang pump needs before the reward zone.

    The point-mass pendulum with viscous damping; see :func:`pumping_reversals`. This is the
    count behind the paper's "at least 3 extra swings" (Sec. III-B).
    """
    return pumping_reversals(torque_limit(torque_ratio), inertia=HINGE_INERTIA,
                             gravity_torque=GRAVITY_TORQUE, damping=damping, dt=dt,
                             max_steps=max_steps)


def pumping_reversals(u_max: float, *, inertia: float, gravity_torque: float,
                      damping: float = 0.0, coulomb: float = 0.0, dt: float = DEFAULT_DT,
                      max_steps: int = 100_000) -> int:
    """Velocity reversals of a full-torque bang-bang pump before it first enters the zone.

    Torque = u_max * sign(omega); at rest +u_max at the start (the initial push), later
    against the last direction of motion (a pump that friction stopped at a turning point
    pushes back). Stepped with the analytic simulator's equations (implicit viscous damping, Coulomb friction as the
    torque that would stop the joint this step clipped to +-coulomb) in NumPy float64.
    Returns -1 if the zone is never reached.
    """
    qpos = qvel = 0.0
    reversals = 0
    last_sign = 0.0
    inv_mass = 1.0 / (inertia + dt * damping)
    for _ in range(max_steps):  # a scalar reference integrator, not a hot path
        torque = u_max * (np.sign(qvel) if qvel != 0 else (-last_sign or 1.0))
        qfrc = torque - gravity_torque * math.sin(qpos) - damping * qvel
        qvel += dt * qfrc * inv_mass
        if coulomb:
            stop = -qvel / (dt * inv_mass)  # the friction torque that would stop the joint
            qvel += dt * min(max(stop, -coulomb), coulomb) * inv_mass
        qpos += dt * qvel
        s = float(np.sign(qvel))
        if s != 0 and last_sign != 0 and s != last_sign:
            reversals += 1
        if s != 0:
            last_sign = s
        if abs(math.remainder(qpos - math.pi, 2 * math.pi)) < REWARD_ZONE:
            return reversals
    return -1
