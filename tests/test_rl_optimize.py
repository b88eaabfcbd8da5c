"""``jpgpe.optimize`` on a :class:`jpgpe.rl.EnvTask`: the pendulum through the env/policy
layer gives the task's own results, and observation statistics are carried per run."""
from __future__ import annotations

import jax
import numpy as np

import jpgpe
from jpgpe.tasks.pendulum import Pendulum


def _sys(task, pairs=2):
    return jpgpe.SysMPGPE(task.num_params, (-1.0, 1.0), num_pairs=pairs)


def test_the_pendulum_through_envtask_gives_the_task_results():
    task = Pendulum(simulator="analytic", num_steps=120, damping=0.1)
    env_task = jpgpe.rl.pendulum_task(task)
    s = jpgpe.SysMPGPE(task.num_params, task.init_interval, num_pairs=2)
    kw = dict(num_evaluations=4 * 12, num_runs=2, num_log_points=3, progress=False)
    direct = jpgpe.optimize(s, task.rollout, jax.random.key(3), **kw)
    through = jpgpe.optimize(s, env_task, jax.random.key(3), **kw)
    assert through.final_fitness_state == ()
    for field in ("best_reward", "best_so_far", "mean_reward", "center_reward"):
        np.testing.assert_array_equal(getattr(through, field), getattr(direct, field))


def test_observation_statistics_are_carried_per_run():
    task = Pendulum(simulator="analytic", num_steps=30)
    policy = jpgpe.rl.LinearPolicy(2, 1)
    env_task = jpgpe.rl.EnvTask(task.env, policy, episode_length=30, normalize_obs=True)
    s = _sys(env_task)
    res = jpgpe.optimize(s, env_task, jax.random.key(0), num_evaluations=4 * 5, num_runs=3,
                         num_log_points=2, progress=False)
    stats = res.final_fitness_state
    # 5 updates x (4 rollouts + the centre's, in the same batch) x 30 observations; the
    # centre's separate evaluation at the end of each segment is not counted
    np.testing.assert_allclose(np.asarray(stats.count), [5 * 5 * 30] * 3)
    assert np.asarray(stats.mean).shape == (3, 2)
    assert res.center_params.shape == (3, env_task.num_params)
    params = env_task.unflatten(res.center_params[0])
    assert jax.tree.structure(params) == jax.tree.structure(policy.init(jax.random.key(0)))
