"""Tests of jpgpe.rl.EnvTask on a toy point-mass environment against a plain Python rollout:
returns with early termination masked, common random numbers, observation statistics and
normalisation over two updates, non-finite observations and rewards, and bad input."""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe import rl
from jpgpe.rl import running_stats

BOUND = 1.0  # the point mass's episode ends once |pos| > BOUND


class PointState(NamedTuple):
    pos: jax.Array
    vel: jax.Array
    reward: jax.Array
    done: jax.Array
    broken: jax.Array  # the observation is NaN (the dynamics go on)

    @property
    def obs(self):
        return jnp.where(self.broken, jnp.nan, jnp.stack([self.pos, self.vel]))


class PointMass:
    """A 1-D point mass pushed by a force in [-1, 1]; reward 1 - pos^2 per step; done once
    |pos| > BOUND. A NaN action counts as 0, so NaN observations need not reach the
    rewards. ``nan_after_done``: observations and rewards become NaN after the end;
    ``nan_beyond``: the observation is NaN once pos exceeds it; ``nan_reward``: the reward
    is NaN once pos > 0.3; ``nan_at_end``: a NaN observation on the step that ends the
    episode.
    """

    action_size = 1

    def __init__(self, nan_after_done=False, nan_beyond=None, nan_reward=False,
                 nan_at_end=False):
        self.nan_after_done, self.nan_beyond = nan_after_done, nan_beyond
        self.nan_reward, self.nan_at_end = nan_reward, nan_at_end

    def reset(self, key):
        pos = jax.random.uniform(key, (), jnp.float32, -0.5, 0.5)
        zero = jnp.zeros((), jnp.float32)
        return PointState(pos, zero, zero, zero, jnp.asarray(False))

    def step(self, state, action):
        vel = state.vel + 0.2 * jnp.nan_to_num(action[0], nan=0.0)
        pos = state.pos + 0.2 * vel
        reward = 1.0 - pos**2
        if self.nan_after_done:
            pos = jnp.where(state.done > 0, jnp.nan, pos)
            reward = jnp.where(state.done > 0, jnp.nan, reward)
        if self.nan_reward:
            reward = jnp.where(pos > 0.3, jnp.nan, reward)
        done = jnp.maximum(state.done, (jnp.abs(pos) > BOUND).astype(jnp.float32))
        broken = state.broken
        if self.nan_beyond is not None:
            broken = broken | (pos > self.nan_beyond)
        if self.nan_at_end:
            broken = broken | (done > state.done)
        return PointState(pos, vel, reward, done, broken)


def reference(env, policy, population, key, num_episodes, length, stats=None, clip=10.0):
    """Values and the observations seen, by a Python loop over members, episodes and steps."""
    keys = jax.random.split(key, num_episodes)
    values, seen, lengths = [], [], []
    for flat in np.asarray(population):
        params = policy.unflatten(jnp.asarray(flat))
        returns = []
        for k in keys:
            state, ret = env.reset(k), 0.0
            for t in range(length):
                obs = np.asarray(state.obs, np.float64)
                seen.append(obs)
                x = obs
                if stats is not None and stats[0] > 0:
                    x = np.clip((obs - stats[1]) / np.sqrt(stats[2] + 1e-8), -clip, clip)
                state = env.step(state, policy.apply(params, jnp.asarray(x, jnp.float32)))
                ret += float(state.reward)
                if float(state.done) != 0:
                    break
            lengths.append(t + 1)
            returns.append(ret)
        values.append(np.mean(returns))
    return np.array(values), np.array(seen), np.array(lengths)


def population(policy, size, seed=0, scale=2.0):
    return scale * jax.random.normal(jax.random.PRNGKey(seed), (size, policy.num_params))


POLICY = rl.LinearPolicy(2, 1)
KEY = jax.random.PRNGKey(42)


def test_returns_match_a_python_loop_with_early_termination_masked():
    env = PointMass()
    task = rl.EnvTask(env, POLICY, episode_length=25, num_episodes=3)
    params = population(POLICY, 5)
    values, state = task.evaluate(params, KEY, task.init_state(KEY))
    want, _, lengths = reference(env, POLICY, params, KEY, 3, 25)
    assert state == ()
    assert (lengths < 25).any() and (lengths == 25).any()  # both kinds of episode occur
    np.testing.assert_allclose(np.asarray(values), want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(task(params, KEY)), want, rtol=1e-5, atol=1e-5)


def test_nothing_after_the_end_counts_even_nan():
    task = rl.EnvTask(PointMass(nan_after_done=True), POLICY, episode_length=25,
                      num_episodes=3)
    params = population(POLICY, 5)
    want, _, lengths = reference(PointMass(), POLICY, params, KEY, 3, 25)
    assert (lengths < 25).any()
    np.testing.assert_allclose(np.asarray(task(params, KEY)), want, rtol=1e-5, atol=1e-5)


def test_common_random_numbers_across_the_population():
    env = PointMass()
    task = rl.EnvTask(env, POLICY, episode_length=20, num_episodes=2)
    params = population(POLICY, 6)
    values = np.asarray(task(params, KEY))
    # each member's value is the one it gets alone: the same reset keys for every row
    alone = [float(task(params[i:i + 1], KEY)[0]) for i in range(6)]
    np.testing.assert_array_equal(values, np.float32(alone))
    same = np.asarray(task(jnp.tile(params[:1], (4, 1)), KEY))
    assert np.all(same == same[0])
    # the episodes of one evaluation do differ, and so do evaluations with other keys
    starts = jax.vmap(env.reset)(jax.random.split(KEY, 2)).pos
    assert starts[0] != starts[1]
    assert not np.array_equal(values, np.asarray(task(params, jax.random.PRNGKey(7))))


def test_evaluate_policy_is_the_mean_return_on_the_given_seeds():
    env = PointMass()
    task = rl.EnvTask(env, POLICY, episode_length=20, num_episodes=2)
    flat = population(POLICY, 1)[0]
    got = float(task.evaluate_policy(flat, KEY, num_episodes=4))
    want = reference(env, POLICY, flat[None], KEY, 4, 20)[0][0]
    assert got == pytest.approx(want, rel=1e-5)
    assert float(task.evaluate_policy(flat, KEY)) == pytest.approx(
        reference(env, POLICY, flat[None], KEY, 2, 20)[0][0], rel=1e-5)


def test_obs_statistics_and_normalisation_over_two_updates():
    env = PointMass()
    task = rl.EnvTask(env, POLICY, episode_length=20, num_episodes=2, normalize_obs=True,
                      obs_clip=3.0)
    params = population(POLICY, 4)
    state0 = task.init_state(KEY)
    assert float(state0.count) == 0
    values1, state1 = task.evaluate(params, KEY, state0)
    want1, seen1, _ = reference(env, POLICY, params, KEY, 2, 20)  # no statistics yet
    np.testing.assert_allclose(np.asarray(values1), want1, rtol=1e-5, atol=1e-5)
    assert float(state1.count) == len(seen1)
    np.testing.assert_allclose(np.asarray(state1.mean), seen1.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(state1.var), seen1.var(0), rtol=1e-4, atol=1e-6)

    key2 = jax.random.PRNGKey(5)
    values2, state2 = jax.jit(task.evaluate)(params, key2, state1)
    stats1 = tuple(np.asarray(x, np.float64) for x in state1)
    want2, seen2, _ = reference(env, POLICY, params, key2, 2, 20, stats1, clip=3.0)
    np.testing.assert_allclose(np.asarray(values2), want2, rtol=1e-4, atol=1e-4)
    both = np.concatenate([seen1, seen2])
    assert float(state2.count) == len(both)
    np.testing.assert_allclose(np.asarray(state2.mean), both.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(state2.var), both.var(0), rtol=1e-4, atol=1e-6)
    # the keyed fitness starts from no statistics: the first update's values
    np.testing.assert_allclose(np.asarray(task(params, KEY)), np.asarray(values1))


def test_running_stats_merge_equals_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, (3, 40, 2)).astype(np.float32)
    weights = rng.random((3, 40)) < 0.7

    def run(xs, ws):
        acc = running_stats.start(2, jnp.float32)
        for xi, wi in zip(xs, ws):
            acc = running_stats.accumulate(acc, xi, wi)
        return acc

    accs = [run(x[i], weights[i]) for i in range(3)]
    batched = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *accs[:2])
    merged = running_stats.merge(running_stats.combine(batched), running_stats.combine(
        jax.tree_util.tree_map(lambda a: a[None], accs[2])))
    kept = x[weights]
    assert float(merged.count) == len(kept)
    np.testing.assert_allclose(np.asarray(merged.mean), kept.mean(0), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(merged.var), kept.var(0), rtol=1e-4)
    empty = running_stats.empty(2, jnp.float32)
    same = running_stats.merge(empty, merged)
    np.testing.assert_allclose(np.asarray(same.var), np.asarray(merged.var), rtol=1e-6)
    obs = jnp.array([100.0, -3.0])
    np.testing.assert_array_equal(np.asarray(running_stats.normalize(empty, obs, 1.0)), obs)
    z = np.asarray(running_stats.normalize(merged, obs, 2.0))
    assert z[0] == 2.0 and -2.0 <= z[1] < 0


@pytest.mark.parametrize("env", [PointMass(nan_beyond=0.3), PointMass(nan_reward=True)],
                         ids=["obs", "reward"])
def test_nonfinite_observations_or_rewards_make_the_value_nan(env):
    task = rl.EnvTask(env, POLICY, episode_length=30, normalize_obs=True)
    push = lambda b: POLICY.flatten({"kernel": jnp.zeros((2, 1)), "bias": jnp.full((1,), b)})
    params = jnp.stack([push(1.0), push(-1.0)])  # pushed right into NaN, or left, away
    values, state = task.evaluate(params, KEY, task.init_state())
    assert np.isnan(values[0]) and np.isfinite(values[1])
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in state)
    assert float(state.count) > 0


def test_nan_on_the_step_that_ends_the_episode_counts():
    flat = POLICY.flatten({"kernel": jnp.zeros((2, 1)), "bias": jnp.ones((1,))})
    ends = rl.EnvTask(PointMass(), POLICY, episode_length=40)
    assert np.isfinite(float(ends.evaluate_policy(flat, KEY)))
    task = rl.EnvTask(PointMass(nan_at_end=True), POLICY, episode_length=40)
    assert np.isnan(float(task.evaluate_policy(flat, KEY)))


def test_bad_input_is_refused_in_the_constructor():
    env = PointMass()
    for bad in (0, -3):
        with pytest.raises(ValueError, match="episode_length must be an integer >= 1"):
            rl.EnvTask(env, POLICY, episode_length=bad)
        with pytest.raises(ValueError, match="num_episodes must be an integer >= 1"):
            rl.EnvTask(env, POLICY, episode_length=5, num_episodes=bad)
    with pytest.raises(TypeError, match="episode_length must be an integer"):
        rl.EnvTask(env, POLICY, episode_length=5.0)
    with pytest.raises(ValueError, match="policy obs_size=3 does not match the env's obs_size=2"):
        rl.EnvTask(env, rl.LinearPolicy(3, 1), episode_length=5)
    with pytest.raises(ValueError, match="action_size=2 does not match the env's action_size=1"):
        rl.EnvTask(env, rl.MLPPolicy(2, 2, hidden=(4,)), episode_length=5)
    wrong = rl.FunctionPolicy(lambda p, o: p * o[0], jnp.zeros(3))
    with pytest.raises(ValueError, match=r"one action \(1,\)"):
        rl.EnvTask(env, wrong, episode_length=5)
    with pytest.raises(TypeError, match="must be a jpgpe.rl policy"):
        rl.EnvTask(env, lambda p, o: o, episode_length=5)
    with pytest.raises(TypeError, match="normalize_obs must be True or False"):
        rl.EnvTask(env, POLICY, episode_length=5, normalize_obs=1)
    with pytest.raises(ValueError, match="obs_clip must be finite and > 0"):
        rl.EnvTask(env, POLICY, episode_length=5, obs_clip=0)
    with pytest.raises(TypeError, match="must have a reset method"):
        rl.EnvTask(object(), POLICY, episode_length=5)


def test_bad_calls_say_what_is_allowed():
    task = rl.EnvTask(PointMass(), POLICY, episode_length=5, normalize_obs=True)
    state = task.init_state()
    with pytest.raises(ValueError, match=r"population \(P, 3\)"):
        task.evaluate(jnp.zeros((4, 2)), KEY, state)
    with pytest.raises(ValueError, match=r"population \(P, 3\)"):
        task.evaluate(jnp.zeros(3), KEY, state)
    with pytest.raises(ValueError, match="state must be what init_state"):
        task.evaluate(jnp.zeros((4, 3)), KEY, ())
    with pytest.raises(ValueError, match=r"one flat vector \(3,\)"):
        task.evaluate_policy(jnp.zeros((1, 3)), KEY)
    with pytest.raises(ValueError, match="num_episodes must be an integer >= 1"):
        task.evaluate_policy(jnp.zeros(3), KEY, num_episodes=0)


def test_evaluate_jits_and_vmaps_over_runs():
    task = rl.EnvTask(PointMass(), POLICY, episode_length=10, normalize_obs=True)
    params = jnp.stack([population(POLICY, 4, seed=s) for s in range(3)])  # (runs, P, n)
    keys = jax.random.split(KEY, 3)
    states = jax.vmap(task.init_state)(keys)
    values, new = jax.jit(jax.vmap(task.evaluate))(params, keys, states)
    assert values.shape == (3, 4) and new.mean.shape == (3, 2)
    for r in range(3):
        v, s = task.evaluate(params[r], keys[r], task.init_state())
        np.testing.assert_allclose(np.asarray(values[r]), np.asarray(v), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(new.var[r]), np.asarray(s.var), rtol=1e-6)
    assert task.num_params == 3 and task.init_params(KEY).shape == (3,)
    assert set(task.unflatten(params[0, 0])) == {"kernel", "bias"}


def test_a_result_is_scored_run_by_run_with_its_own_statistics():
    """evaluate_result scores each run's final centre on the same seeds, normalised with
    that run's statistics (as evaluate_policy with them), and a normalising task scored
    without statistics is an error, not a silent evaluation without normalisation."""
    import jpgpe

    env = PointMass()
    task = rl.EnvTask(env, POLICY, episode_length=20, normalize_obs=True)
    s = jpgpe.SysMPGPE(task.num_params, (-1.0, 1.0), num_pairs=2)
    res = jpgpe.optimize(s, task, KEY, num_evaluations=4 * 3, num_runs=3, progress=False)
    got = np.asarray(task.evaluate_result(res, KEY, num_episodes=3))
    assert got.shape == (3,)
    for r in range(3):
        own = jax.tree.map(lambda x: x[r], res.final_fitness_state)
        want = float(task.evaluate_policy(res.center_params[r], KEY, 3, own))
        assert got[r] == pytest.approx(want, rel=1e-5)
        assert want == pytest.approx(reference(env, POLICY, res.center_params[r][None], KEY, 3,
                                               20, stats=own)[0][0], rel=1e-4)
    with pytest.raises(ValueError, match="this task normalises observations: pass state="):
        task.evaluate_policy(res.center_params[0], KEY)
    plain = rl.EnvTask(env, POLICY, episode_length=20)
    assert np.asarray(plain.evaluate_result(res, KEY)).shape == (3,)


def test_the_episode_length_defaults_to_the_envs_own():
    """``env.episode_length`` or a Playground config's ``episode_length``; one given wins;
    an env without one (the project's pendulum, a bare env) says to pass it."""
    from types import SimpleNamespace

    from jpgpe.tasks.pendulum import PendulumEnv

    class Own(PointMass):
        episode_length = 12

    class Configured(PointMass):
        _config = SimpleNamespace(episode_length=30)  # as MjxEnv._config, a ConfigDict

    assert rl.EnvTask(Own(), POLICY).episode_length == 12
    assert rl.EnvTask(Configured(), POLICY).episode_length == 30
    assert rl.EnvTask(Configured(), POLICY, episode_length=5).episode_length == 5
    returns = rl.EnvTask(Own(), POLICY)(population(POLICY, 3), KEY)
    np.testing.assert_allclose(returns, rl.EnvTask(PointMass(), POLICY, episode_length=12)(
        population(POLICY, 3), KEY))
    for env in (PointMass(), PendulumEnv(simulator="analytic")):
        with pytest.raises(ValueError, match=f"{type(env).__name__} has no episode length of "
                                             "its own .*: pass episode_length=<time steps"):
            rl.EnvTask(env, POLICY)
    Own.episode_length = 0
    with pytest.raises(ValueError, match="env.episode_length must be an integer >= 1, got 0"):
        rl.EnvTask(Own(), POLICY)


def test_a_playground_envs_episode_length_is_its_configs():
    pytest.importorskip("mujoco_playground")
    for given, want in (({}, 1000), ({"episode_length": 7}, 7)):
        env = rl.from_playground("CartpoleBalance", **given)
        policy = rl.LinearPolicy(env.observation_size, env.action_size)
        assert rl.EnvTask(env, policy).episode_length == want


def _python_return(env, policy, flat, key, length):
    """One episode's return and steps by a Python loop over steps (no normalisation)."""
    params, (state, ret) = policy.unflatten(jnp.asarray(flat)), (env.reset(key), 0.0)
    for t in range(length):
        state = env.step(state, policy.apply(params, state.obs))
        ret += float(state.reward)
        if float(state.done) != 0:
            break
    return ret, t + 1


def test_the_centre_gets_its_own_episodes_in_the_populations_call():
    env, length = PointMass(), 30
    task = rl.EnvTask(env, POLICY, episode_length=length, num_episodes=2, center_episodes=5,
                      normalize_obs=True)
    pop, center = population(POLICY, 3), population(POLICY, 1, seed=1)[0]
    values, value, state = task.evaluate_with_center(pop, center, KEY, task.init_state())
    alone, _ = task.evaluate(pop, KEY, task.init_state())
    np.testing.assert_array_equal(values, alone)  # the population as evaluate does
    # the centre's keys: the population's 2, then 3 of its own from fold_in(key, 1)
    keys = list(jax.random.split(KEY, 2)) + list(jax.random.split(jax.random.fold_in(KEY, 1), 3))
    episodes = np.array([_python_return(env, POLICY, center, k, length) for k in keys])
    np.testing.assert_allclose(value, episodes[:, 0].mean(), rtol=1e-5)
    _, _, lengths = reference(env, POLICY, pop, KEY, 2, length)
    assert int(state.count) == lengths.sum() + episodes[:, 1].sum()  # all merged
    fewer = rl.EnvTask(env, POLICY, episode_length=length, num_episodes=2, center_episodes=1)
    one = fewer.evaluate_with_center(pop, center, KEY, ())[1]
    np.testing.assert_allclose(one, _python_return(env, POLICY, center, keys[0], length)[0],
                               rtol=1e-5)  # fewer than the population: its first keys


def test_by_default_the_centre_is_one_more_row_of_the_batch():
    task = rl.EnvTask(PointMass(), POLICY, episode_length=30, num_episodes=3,
                      normalize_obs=True)
    pop, center = population(POLICY, 4), population(POLICY, 1, seed=1)[0]
    values, value, state = task.evaluate_with_center(pop, center, KEY, task.init_state())
    rows, together = task.evaluate(jnp.concatenate([pop, center[None]]), KEY,
                                   task.init_state())
    np.testing.assert_array_equal(values, rows[:-1])
    np.testing.assert_array_equal(value, rows[-1])
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(together)):
        np.testing.assert_array_equal(a, b)


def test_optimize_evaluates_the_centre_with_center_episodes():
    traced = []

    class Counting(rl.EnvTask):
        def _rollouts(self, rows, keys, stats):
            traced.append(rows.shape[0])  # at trace time: the episodes of one call
            return super()._rollouts(rows, keys, stats)

    task = Counting(PointMass(), POLICY, episode_length=10, center_episodes=3)
    strategy = jpgpe.PGPE(task.num_params, (-1.0, 1.0), num_pairs=2)  # 4 per update
    res = jpgpe.optimize(strategy, task, jax.random.key(0), num_evaluations=40, num_runs=2,
                         num_log_points=2, progress=False)
    assert 4 + 3 in traced and 0 + 3 in traced  # every update's call, and the last point's
    assert 4 + 1 not in traced  # not the centre as one row of one episode
    assert np.all(np.isfinite(res.center_reward))
