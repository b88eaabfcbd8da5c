"""Under-powered pendulum swing-up and balance (paper Sec. III-B, Figs. 7/8), in MJX and in JAX.

The task: a single hinge pendulum starts at rest hanging down; a motor too weak to lift it
directly must pump energy with several swings, then hold the pole upright. Reward is 1 for
every time step whose (post-step) angle is within ``REWARD_ZONE`` = 0.14 rad of upright, so a
2000-step episode scores at most 2000. The controller is the paper's deterministic linear
policy on three inputs (bias, angle, angular velocity) squashed by ``tanh``::

    u = u_max * tanh(w0 * 1 + w1 * a + w2 * omega)

Modules, one job each:

* :mod:`.physics` -- constants, the angle convention, the reward zone;
* :mod:`.mjcf` -- the MuJoCo model;
* :mod:`.simulators` -- the MJX simulator and its plain-JAX ("analytic") twin, one interface;
* :mod:`.env` -- :class:`PendulumEnv`, ``reset(key)`` / ``step(state, action)`` in the
  MJX / Brax / Playground style, observation ``[qpos, qvel]``;
* :mod:`.policy` -- the paper's controller, a ``(params, obs) -> action`` function;
* :mod:`.rollout` -- episodes of any env under any policy (``lax.scan`` over ``env.step``);
* :mod:`.task` -- :class:`Pendulum`, env + controller as a fitness function, and
  :func:`pybrain_pendulum`, the author's public PyBrain pole as a configuration of it;
* :mod:`.traced_constants` -- many pendulums in one compiled rollout (constants as traced
  values).

Physics (both simulators): point-mass-like pole, 1 kg at 1 m (tiny inertia ``POLE_INERTIA``
about its centre of mass so MuJoCo has a valid body), g = 9.81 m/s^2, viscous joint damping
``damping`` (N m s/rad), dt = 0.01 s, MuJoCo's semi-implicit Euler integrator with implicit
damping, contacts and constraints disabled (equations in :mod:`.simulators`).

Damping: default 0.01 (small). Beware that it changes the task a lot: with b <= 0.05 the
balancing optima are chaotic and narrower than 0.01 in weight space; b = 0.1 widens them so
much that PGPE and SyS-MPGPE both find them (docs/research/pendulum.md). Since
balancing trajectories are chaotic, rounding-level changes (simulator, dtype, MJX's
``jacobian``) do change individual balancing returns.

Torque ratio ``r = u_max / (m g l)``: default 0.25. With full-torque energy pumping from rest
the pendulum then needs 3 direction reversals before it first enters the reward zone (the
paper's "at least 3 extra swings"; the standard task needs 1). 0.25 sits in the middle of the
band of ratios (about 0.225-0.295, frictionless) that give exactly 3, so the count does not
hinge on small damping or integration error, and it is well above sin(0.14) ~= 0.14, the
least torque that can hold the pole at the edge of the zone.
"""
from jpgpe.tasks.pendulum.env import EnvState, PendulumEnv
from jpgpe.tasks.pendulum.mjcf import make_mjcf
from jpgpe.tasks.pendulum.physics import (DEFAULT_DAMPING, DEFAULT_DT, DEFAULT_NUM_STEPS,
                                          DEFAULT_TORQUE_RATIO, GRAVITY, LENGTH, MASS,
                                          NUM_PARAMS, PENDULUM_INIT_INTERVAL, POLE_INERTIA,
                                          POLES, PYBRAIN_POLE, REWARD_ZONE, Pole,
                                          distance_from_upright, energy_pumping_reversals,
                                          in_reward_zone, pumping_reversals, wrap_angle)
from jpgpe.tasks.pendulum.policy import make_paper_controller, paper_controller
from jpgpe.tasks.pendulum.rollout import episode, rollout_returns, rollout_steps
from jpgpe.tasks.pendulum.task import Pendulum, pybrain_pendulum

__all__ = [
    "Pendulum",
    "pybrain_pendulum",
    "Pole",
    "POLES",
    "PYBRAIN_POLE",
    "pumping_reversals",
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
    "PendulumEnv",
    "EnvState",
    "paper_controller",
    "make_paper_controller",
    "episode",
    "rollout_returns",
    "rollout_steps",
]
