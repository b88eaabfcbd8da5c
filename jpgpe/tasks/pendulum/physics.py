"""The pendulum's physical constants, the angle convention and the reward zone (Sec. III-B).

Angles are hinge angles measured from hanging down (0 = down, +-pi = upright), unwrapped
(``qpos`` keeps counting full turns). The reward zone is the paper's: strictly within
``REWARD_ZONE`` rad of upright, any number of turns.
"""
from __future__ import annotations

import math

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

    Torque = +u_max at rest (the initial push), else u_max * sign(omega); stepped with the
    analytic simulator's equations in NumPy float64. Returns -1 if the zone is never reached.
    This is the count behind the paper's "at least 3 extra swings" (Sec. III-B).
    """
    u_max = torque_limit(torque_ratio)
    qpos = qvel = 0.0
    reversals = 0
    last_sign = 0.0
    for _ in range(max_steps):  # a scalar reference integrator, not a hot path
        torque = u_max * (np.sign(qvel) if qvel != 0 else 1.0)
        qfrc = torque - GRAVITY_TORQUE * math.sin(qpos) - damping * qvel
        qvel += dt * qfrc / (HINGE_INERTIA + dt * damping)
        qpos += dt * qvel
        s = float(np.sign(qvel))
        if s != 0 and last_sign != 0 and s != last_sign:
            reversals += 1
        if s != 0:
            last_sign = s
        if abs(math.remainder(qpos - math.pi, 2 * math.pi)) < REWARD_ZONE:
            return reversals
    return -1
