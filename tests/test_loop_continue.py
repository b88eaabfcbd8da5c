"""Continuing runs and telling the loop what is known: warm starts, the resume message,
checkpoint messages, and ``known_optimum`` in the fitness function's own units."""
from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.tasks.rastrigin import rastrigin

BOX = (-5.12, 5.12)
KW = dict(num_runs=3, progress=False)


def _states_equal(a, b):
    for x, y in zip(jax.tree.leaves(a.final_state), jax.tree.leaves(b.final_state)):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("maximize", [True, False])
def test_a_warm_started_run_ends_where_one_longer_run_ends(maximize):
    s = jpgpe.SysMPGPE(6, BOX, num_pairs=2)
    key = jax.random.key(8)
    long = jpgpe.optimize(s, rastrigin, key, num_evaluations=4 * 30, num_log_points=6,
                          maximize=maximize, **KW)
    # two halves of one schedule (3 chunks of 5 updates): the second reuses the first's program
    first = jpgpe.optimize(s, rastrigin, key, num_evaluations=4 * 15, num_log_points=3,
                           maximize=maximize, **KW)
    rest = jpgpe.optimize(s, rastrigin, jax.random.key(99), num_evaluations=4 * 15,
                          num_log_points=3, maximize=maximize, warm_start=first, **KW)
    _states_equal(long, rest)  # the key argument is not used: the runs carry their keys
    np.testing.assert_array_equal(rest.best_reward, long.best_reward)
    np.testing.assert_array_equal(rest.final_key, long.final_key)
    np.testing.assert_array_equal(rest.evaluations, [4 * 20, 4 * 25, 4 * 30])  # counted on


def test_warm_start_refuses_results_it_cannot_continue():
    s = jpgpe.PGPE(4, BOX)
    res = jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20, **KW)
    with pytest.raises(ValueError, match="num_runs=2"):
        jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20, num_runs=2,
                       warm_start=res, progress=False)
    with pytest.raises(ValueError, match="maximize=False"):
        jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20, maximize=False,
                       warm_start=res, **KW)
    with pytest.raises(ValueError, match="comes from PGPE"):
        jpgpe.optimize(jpgpe.PGPE(5, BOX), rastrigin, jax.random.key(0), num_evaluations=20,
                       warm_start=res, **KW)
    with pytest.raises(TypeError, match="OptimizeResult"):
        jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20,
                       warm_start=res.final_state, **KW)


def test_resuming_says_where_it_resumed(tmp_path, capsys):
    s = jpgpe.PGPE(4, BOX)
    path = os.path.join(tmp_path, "c.npz")
    kw = dict(num_evaluations=2 * 10, num_runs=2, num_log_points=5, checkpoint_path=path)
    jpgpe.optimize(s, rastrigin, jax.random.key(0), progress=False, **kw)
    jpgpe.optimize(s, rastrigin, jax.random.key(0), progress=True, resume=True, **kw)
    assert "PGPE: resumed at 20 evaluations per run from" in capsys.readouterr().err
    with pytest.raises(jpgpe.CheckpointError, match="warm_start=result"):
        jpgpe.optimize(s, rastrigin, jax.random.key(0), progress=False, resume=True,
                       **{**kw, "num_evaluations": 40})


def test_a_corrupt_checkpoint_message_carries_no_numpy_advice(tmp_path):
    path = os.path.join(tmp_path, "c.npz")
    np.savez(path, __header__=np.array([{"a": 1}], dtype=object))  # needs pickle to read
    s = jpgpe.PGPE(4, BOX)
    with pytest.raises(jpgpe.CheckpointError, match="corrupt") as err:
        jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20,
                       checkpoint_path=path, resume=True, **KW)
    assert "pickle" not in str(err.value)


@pytest.mark.parametrize("maximize", [True, False])
def test_known_optimum_is_taken_in_fitness_units(maximize):
    """Minimise f = 5 + |x|^2 (optimum 5) or maximise f = -5 - |x|^2 (optimum -5)."""
    sign = 1.0 if maximize else -1.0

    def f(x):
        return -sign * (5.0 + jnp.sum(x ** 2, -1))

    s = jpgpe.SysMPGPE(3, (-1.0, 1.0))
    optimum = -sign * 5.0
    res = jpgpe.optimize(s, f, jax.random.key(1), num_evaluations=20, maximize=maximize,
                         known_optimum=optimum, **KW)
    # the strategy maximises sign * f, whose maximum is sign * optimum = -5 either way
    np.testing.assert_array_equal(res.hyperparams.max_reward, [-5.0] * 3)
    hp = s.default_hyperparams()._replace(max_reward=-5.0)
    ref = jpgpe.optimize(s, f, jax.random.key(1), num_evaluations=20, maximize=maximize,
                         hyperparams=hp, **KW)
    _states_equal(res, ref)


def test_known_optimum_errors():
    with pytest.raises(ValueError, match="ES has none"):
        jpgpe.optimize(jpgpe.ES(3, BOX, num_parents=2, num_offspring=4), rastrigin,
                       jax.random.key(0), num_evaluations=20, known_optimum=0.0, **KW)
    s = jpgpe.SysMPGPE(3, BOX, max_reward=1.0)
    with pytest.raises(ValueError, match="not both"):
        jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=20,
                       known_optimum=0.0, **KW)
    with pytest.raises(ValueError, match="must be finite"):
        jpgpe.optimize(jpgpe.SysMPGPE(3, BOX), rastrigin, jax.random.key(0),
                       num_evaluations=20, known_optimum=np.inf, **KW)
