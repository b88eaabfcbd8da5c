"""optimize_together: several strategies in one loop give each strategy optimize's result."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe

FIELDS = ("best_reward", "best_params", "center_params", "evaluations", "mean_reward",
          "best_so_far", "center_reward", "num_nonfinite", "final_key")
N = 2


def elementwise(x):
    """No reduction and no fusable multiply-add: the same bits in any compiled batch."""
    return -jnp.abs(x[:, 0] - 1.5) - jnp.abs(x[:, 1] + 0.5)


def keyed(x, key):
    return elementwise(x) + jax.random.uniform(key, ())


def _pair():
    return jpgpe.SysMPGPE(N, (-2.0, 2.0), num_components=3), jpgpe.PGPE(N, (-2.0, 2.0))


def _separately(strategies, fitness_fn, keys, runs, **kwargs):
    return [jpgpe.optimize(s, fitness_fn, k, num_runs=r, progress=False, **kwargs)
            for s, k, r in zip(strategies, keys, runs)]


def _assert_same(got, want):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    for a, b in zip(jax.tree.leaves(got.final_state), jax.tree.leaves(want.final_state)):
        np.testing.assert_array_equal(a, b)
    assert got.strategy == want.strategy and got.maximize == want.maximize


def test_each_strategy_gets_its_optimize_result():
    strategies, keys, runs = _pair(), [jax.random.key(3), jax.random.key(4)], [3, 2]
    sizes = dict(num_evaluations=130, num_log_points=7)  # 65 updates: a shorter last chunk
    together = jpgpe.optimize_together(strategies, elementwise, keys, num_runs=runs,
                                       progress=False, **sizes)
    for got, want in zip(together, _separately(strategies, elementwise, keys, runs, **sizes)):
        _assert_same(got, want)


def test_keyed_minimising_with_per_strategy_hyperparams_and_known_optimum():
    strategies, keys = _pair(), [jax.random.key(7), jax.random.key(8)]
    hps = [strategies[0].default_hyperparams()._replace(lr_mu=0.05), None]
    sizes = dict(num_evaluations=40, num_log_points=4, maximize=False)
    together = jpgpe.optimize_together(strategies, keyed, keys, num_runs=2, progress=False,
                                       hyperparams=hps, known_optimum=[-1.0, None], **sizes)
    want = [jpgpe.optimize(strategies[0], keyed, keys[0], num_runs=2, progress=False,
                           hyperparams=hps[0], known_optimum=-1.0, **sizes),
            jpgpe.optimize(strategies[1], keyed, keys[1], num_runs=2, progress=False, **sizes)]
    for got, ref in zip(together, want):
        _assert_same(got, ref)
    assert float(together[0].hyperparams.lr_mu[0]) == 0.05
    assert float(together[0].hyperparams.max_reward[0]) == 1.0  # -known_optimum, maximised


def test_bad_calls_say_what_is_wrong():
    sys, pgpe = _pair()
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="one population_size"):
        jpgpe.optimize_together([pgpe, jpgpe.ES(N, (-2.0, 2.0))], elementwise, [key, key],
                                num_evaluations=40)
    with pytest.raises(ValueError, match="one num_params"):
        jpgpe.optimize_together([pgpe, jpgpe.PGPE(N + 1, (-2.0, 2.0))], elementwise, [key, key],
                                num_evaluations=40)
    with pytest.raises(ValueError, match="one per strategy"):
        jpgpe.optimize_together([sys, pgpe], elementwise, [key, key], num_runs=[1, 2, 3],
                                num_evaluations=40)
    with pytest.raises(ValueError, match="2 keys"):
        jpgpe.optimize_together([sys, pgpe], elementwise, key, num_evaluations=40)
    with pytest.raises(ValueError, match="at least one"):
        jpgpe.optimize_together([], elementwise, [], num_evaluations=40)
    task = jpgpe.rl.pendulum_task()
    stateful = jpgpe.rl.EnvTask(task.env, task.policy, episode_length=3, normalize_obs=True)
    strategy = jpgpe.PGPE(stateful.num_params, (-1.0, 1.0))
    with pytest.raises(TypeError, match="stateful"):
        jpgpe.optimize_together([strategy], stateful, [key], num_evaluations=4)


def test_one_hyperparameter_set_serves_every_strategy():
    """A single hyperparameter named tuple is one value for all strategies, not a sequence
    of one per strategy (it is a tuple of 5 fields)."""
    strategies = (jpgpe.SysMPGPE(N, (-2.0, 2.0), num_components=3),
                  jpgpe.SysMPGPE(N, (-2.0, 2.0), num_components=3, sigma_positive_only=False))
    hp = strategies[0].default_hyperparams()._replace(lr_mu=0.05)
    sizes = dict(num_evaluations=20, num_log_points=2, progress=False)
    keys = [jax.random.key(1), jax.random.key(2)]
    once = jpgpe.optimize_together(strategies, elementwise, keys, hyperparams=hp, **sizes)
    listed = jpgpe.optimize_together(strategies, elementwise, keys, hyperparams=[hp, hp],
                                     **sizes)
    for got, want in zip(once, listed):
        _assert_same(got, want)
        assert float(got.hyperparams.lr_mu[0]) == 0.05
