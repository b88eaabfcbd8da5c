"""The project's pendulum (paper Sec. III-B) through jpgpe.rl: its controller as a policy.

:class:`~jpgpe.tasks.pendulum.PendulumEnv` already has the environment protocol, so only
the controller needs an adapter. :func:`pendulum_task` builds the :class:`~.task.EnvTask`
of a :class:`~jpgpe.tasks.pendulum.Pendulum`: the same environment, controller and episode
length, so the same returns for the same weights (the start is deterministic, so the key
does not matter).
"""
from __future__ import annotations

import jax.numpy as jnp

from ..tasks.pendulum import NUM_PARAMS, Pendulum, make_paper_controller
from .policies import FunctionPolicy
from .task import EnvTask


def paper_policy(angle_scale: float = 1.0, velocity_scale: float = 1.0,
                 angle_origin: str = "down", *, dtype=jnp.float32) -> FunctionPolicy:
    """The paper's controller (weights ``(w0, w1, w2)`` in ``dtype``) as a policy on the
    pendulum's observation ``[qpos, qvel]``; the conventions as in
    :func:`~jpgpe.tasks.pendulum.make_paper_controller`."""
    controller = make_paper_controller(angle_scale, velocity_scale, angle_origin)
    return FunctionPolicy(controller, jnp.zeros((NUM_PARAMS,), dtype), obs_size=2,
                          action_size=1)


def pendulum_task(task: Pendulum | None = None, *, num_episodes: int = 1,
                  unroll: int = 1) -> EnvTask:
    """The :class:`~.task.EnvTask` of ``task`` (default ``Pendulum()``)."""
    task = Pendulum() if task is None else task
    policy = paper_policy(**task.policy.keywords, dtype=task.dtype)
    return EnvTask(task.env, policy, episode_length=task.num_steps,
                   num_episodes=num_episodes, unroll=unroll)
