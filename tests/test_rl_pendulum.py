"""The project's pendulum through jpgpe.rl: EnvTask(PendulumEnv, the paper's controller) gives
the Pendulum task's returns bit for bit, in both simulators, chaotic balancing rows included."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe import rl
from jpgpe.tasks.pendulum import Pendulum, PendulumEnv

# Rows 0-5 swing over the top, rows 6-7 never do, row 8 balances (chaotically), as in
# tests/test_pendulum.py's W_REF.
W = np.array([
    [3.6230414, -5.953147, 1.9872861],
    [-10.994999, -7.615068, 14.760775],
    [4.6733036, -0.22768717, 15.002223],
    [4.3082476, 12.203667, 10.937623],
    [-13.268663, -11.981969, 18.988895],
    [1.2956747, 2.7124426, 11.458513],
    [-1.0346019, -2.379349, -7.3056617],
    [-9.5852585, -9.974329, -12.920278],
    [-1.3669, 15.7276, 10.948],
], np.float32)


@pytest.mark.parametrize("simulator, num_steps, options", [
    ("analytic", 2000, {}),
    ("analytic", 2000, dict(damping=0.1, angle_scale=0.5, velocity_scale=0.25)),
    ("mjx", 1000, {}),
], ids=["analytic", "analytic-options", "mjx"])
def test_env_task_returns_equal_the_pendulum_task(simulator, num_steps, options):
    pendulum = Pendulum(simulator=simulator, num_steps=num_steps, **options)
    task = rl.pendulum_task(pendulum)
    assert task.num_params == 3 and task.episode_length == num_steps
    want = np.asarray(pendulum.rollout(W))
    assert (want > 0).sum() >= 2  # rows that reach the zone, not a test of zeros
    np.testing.assert_array_equal(np.asarray(task(W, jax.random.PRNGKey(3))), want)
    values, state = task.evaluate(jnp.asarray(W), jax.random.PRNGKey(4), task.init_state())
    assert state == ()
    np.testing.assert_array_equal(np.asarray(values), want)  # the start ignores the key
    assert float(task.evaluate_policy(W[0], jax.random.PRNGKey(5))) == want[0]


def test_paper_policy_and_other_policies_on_the_pendulum_env():
    policy = rl.paper_policy(angle_origin="up")
    assert (policy.num_params, policy.obs_size, policy.action_size) == (3, 2, 1)
    assert policy.apply_fn.keywords["angle_origin"] == "up"
    env = PendulumEnv(simulator="analytic")
    linear = rl.EnvTask(env, rl.LinearPolicy(2, 1), episode_length=50, normalize_obs=True)
    values, state = linear.evaluate(jnp.ones((3, 3)), jax.random.PRNGKey(0),
                                    linear.init_state())
    assert values.shape == (3,) and float(state.count) == 150
