"""MuJoCo Playground environments through jpgpe.rl (skipped without the rl extra): loading on a
machine picks MJX's JAX backend, sizes are discovered, and a tiny population evaluates."""
import importlib.util

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe import rl

# skipped without it, found without importing it (collecting costs no Playground import)
pytestmark = pytest.mark.skipif(importlib.util.find_spec("mujoco_playground") is None,
                                reason="needs MuJoCo Playground (the rl extra)")


def test_playground_uses_mjx_in_jax():
    for name, obs_size in (("PendulumSwingup", 3), ("CartpoleSwingupSparse", 5)):
        env = rl.from_playground(name)
        assert env.mjx_model.impl.value == "jax"
        assert rl.check_env(env)[:2] == (obs_size, 1)
    assert rl.from_playground("CartpoleSwingup", ctrl_dt=0.02).dt == 0.02


def test_pendulum_swingup_tiny_population():
    env = rl.from_playground("PendulumSwingup")
    policy = rl.LinearPolicy(env.observation_size, env.action_size)
    task = rl.EnvTask(env, policy, episode_length=20, num_episodes=2, normalize_obs=True)
    params = 0.5 * jax.random.normal(jax.random.PRNGKey(0), (4, task.num_params))
    params = params.at[1].set(params[0])  # two equal members see the same episodes
    evaluate = jax.jit(task.evaluate)
    values, state = evaluate(params, jax.random.PRNGKey(1), task.init_state())
    assert values.shape == (4,) and np.all(np.isfinite(values))
    assert values[0] == values[1] and np.all((values >= 0) & (values <= 20))
    assert float(state.count) == 4 * 2 * 20  # Playground's pendulum never terminates
    assert np.all(np.asarray(state.var) > 0)
    # the observation starts with the pole's orientation, two direction cosines
    assert np.all(np.abs(np.asarray(state.mean[:2])) <= 1)
    values2, state2 = evaluate(params, jax.random.PRNGKey(2), state)
    assert float(state2.count) == 2 * float(state.count) and np.all(np.isfinite(values2))
    flat = task.init_params(jax.random.PRNGKey(4))
    assert flat.shape == (task.num_params,) and task.unflatten(flat)["kernel"].shape == (3, 1)
    assert jnp.issubdtype(values.dtype, jnp.floating)
