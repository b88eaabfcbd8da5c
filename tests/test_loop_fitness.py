"""Plain, keyed and stateful fitness through ``optimize``: keys, carried state, checkpoints,
error context, and what a run without a finite value returns."""
from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.loop import driver, fitness
from jpgpe.tasks.rastrigin import rastrigin

from tests.test_loop_accounting import Stop, crash_after_first_checkpoint

BOX = (-5.12, 5.12)


class Counter:
    """A stateful fitness: minus the squared norm; its state counts the updates."""

    def init_state(self, key):
        return jnp.zeros((), jnp.int32)

    def evaluate(self, params, key, state):
        return -jnp.sum(params ** 2, axis=-1), state + 1


def test_kinds_are_told_apart():
    def two(x, key):
        return x.sum(-1)

    def one_with_default(x, scale=1.0):
        return x.sum(-1)

    assert fitness.kind_of(rastrigin) == "plain"
    assert fitness.kind_of(one_with_default) == "plain"
    assert fitness.kind_of(two) == "keyed"
    assert fitness.kind_of(jax.jit(two)) == "keyed"
    assert fitness.kind_of(functools.partial(lambda s, x, key: x.sum(-1), 2.0)) == "keyed"
    assert fitness.kind_of(Counter()) == "stateful"
    with pytest.raises(TypeError, match="fitness_fn must be callable"):
        fitness.kind_of(3)


def test_a_keyed_fitness_gets_one_fresh_key_per_update_shared_by_the_population():
    seen = []

    def keyed(x, key):
        jax.debug.callback(lambda k: seen.append(np.asarray(k).tolist()), key)
        noise = jax.random.normal(key, ())  # one draw for the whole population
        return -jnp.sum(x ** 2, -1) + noise

    s = jpgpe.PGPE(3, BOX)
    jpgpe.optimize(s, keyed, jax.random.key(0), num_evaluations=2 * 6, num_runs=1,
                   num_log_points=2, progress=False)
    keys = [tuple(k) for k in seen]
    assert len(keys) == 6 + 2  # 6 updates, 2 centre evaluations
    assert len(set(keys)) == len(keys)  # every evaluation a fresh key


def test_a_keyed_fitness_draws_the_plain_fitness_samples():
    s = jpgpe.SysMPGPE(6, BOX, num_pairs=2)
    kw = dict(num_evaluations=4 * 20, num_runs=2, num_log_points=3, progress=False)
    plain = jpgpe.optimize(s, rastrigin, jax.random.key(5), **kw)
    keyed = jpgpe.optimize(s, lambda x, key: rastrigin(x), jax.random.key(5), **kw)
    for a, b in zip(jax.tree.leaves(plain.final_state), jax.tree.leaves(keyed.final_state)):
        np.testing.assert_array_equal(a, b)


def test_a_stateful_fitness_carries_its_state_per_run():
    s = jpgpe.SysMPGPE(4, BOX)
    res = jpgpe.optimize(s, Counter(), jax.random.key(1), num_evaluations=2 * 15, num_runs=3,
                         num_log_points=4, progress=False)
    # one count per update; the 4 centre evaluations are not kept
    np.testing.assert_array_equal(res.final_fitness_state, [15, 15, 15])
    assert res.center_params.shape == (3, 4)
    np.testing.assert_allclose(res.center_params, jax.vmap(s.center)(res.final_state))


def test_a_stateful_run_resumes_with_its_state(tmp_path, monkeypatch):
    s = jpgpe.SysMPGPE(4, BOX)
    path = os.path.join(tmp_path, "c.npz")
    kw = dict(num_evaluations=2 * 24, num_runs=2, num_log_points=6, progress=False,
              checkpoint_path=path, checkpoint_every=2)
    counter = Counter()  # one fitness object: the three calls share their programs
    full = jpgpe.optimize(s, counter, jax.random.key(2), **{**kw, "checkpoint_path": None})

    real = crash_after_first_checkpoint(monkeypatch, path)
    with pytest.raises(Stop):
        jpgpe.optimize(s, counter, jax.random.key(2), **kw)
    monkeypatch.setattr(driver, "run_segments", real)
    starts = []
    monkeypatch.setattr(driver, "run_segments",
                        lambda *a: starts.append(a[5]) or real(*a))
    resumed = jpgpe.optimize(s, counter, jax.random.key(2), resume=True, **kw)
    assert starts == [2]  # continued after the 2 checkpointed chunks, not from the start
    np.testing.assert_array_equal(resumed.final_fitness_state, full.final_fitness_state)
    np.testing.assert_array_equal(resumed.best_so_far, full.best_so_far)


def test_errors_while_tracing_the_fitness_say_which_batch_it_got():
    s = jpgpe.PGPE(5, BOX)
    with pytest.raises(TypeError, match=r"fitness_fn failed on a \(2, 5\) float32 batch"):
        jpgpe.optimize(s, lambda x: x @ jnp.ones(7), jax.random.key(0), num_evaluations=20,
                       progress=False)

    class BadState(Counter):
        def evaluate(self, params, key, state):
            return -jnp.sum(params ** 2, axis=-1), (state, state)

    with pytest.raises(ValueError, match="state of the structure"):
        jpgpe.optimize(s, BadState(), jax.random.key(0), num_evaluations=20, progress=False)


def test_a_run_without_a_finite_value_warns_and_has_nan_best_params():
    s = jpgpe.PGPE(3, BOX)
    with pytest.warns(RuntimeWarning, match="2 of 2 runs saw no finite fitness value"):
        res = jpgpe.optimize(s, lambda x: jnp.full(x.shape[:1], jnp.nan), jax.random.key(0),
                             num_evaluations=20, num_runs=2, progress=False)
    assert np.isnan(res.best_params).all() and np.isneginf(res.best_reward).all()
    assert (res.num_nonfinite == 20).all()


@pytest.mark.parametrize("make", [lambda: jpgpe.SysMPGPE(4, BOX),
                                  lambda: jpgpe.ES(4, BOX, num_parents=2, num_offspring=4)])
@pytest.mark.parametrize("runs", [1, 3])
def test_center_takes_the_batched_final_states(make, runs):
    s = make()
    res = jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=8 * 4,
                         num_runs=runs, progress=False)
    np.testing.assert_array_equal(s.center(res.final_state), res.center_params)
    one = jax.tree.map(lambda x: x[0], res.final_state)
    np.testing.assert_array_equal(s.center(one), res.center_params[0])


def test_some_nonfinite_values_warn_with_their_count():
    """NaNs in some runs are reported (how many runs, how many values), not only a run
    that saw nothing finite."""
    def fitness(x):  # NaN wherever the first coordinate is above 1
        return jnp.where(x[:, 0] > 1.0, jnp.nan, -jnp.sum(x ** 2, axis=-1))

    s = jpgpe.PGPE(3, (-3.0, 3.0))
    with pytest.warns(RuntimeWarning, match=r"runs got non-finite fitness values \(\d+ in all"):
        res = jpgpe.optimize(s, fitness, jax.random.key(0), num_evaluations=2 * 30, num_runs=3,
                             progress=False)
    assert res.num_nonfinite.sum() > 0


def test_maximize_takes_only_a_bool_and_a_checkpoint_is_not_overwritten(tmp_path):
    s = jpgpe.PGPE(3, (-3.0, 3.0))
    sphere = lambda x: -jnp.sum(x ** 2, axis=-1)  # noqa: E731
    with pytest.raises(TypeError, match="maximize must be True or False, got 'no'"):
        jpgpe.optimize(s, sphere, jax.random.key(0), num_evaluations=20, maximize="no")
    path = str(tmp_path / "c.npz")
    kw = dict(num_evaluations=20, progress=False, checkpoint_path=path)
    jpgpe.optimize(s, sphere, jax.random.key(0), **kw)
    with pytest.raises(FileExistsError, match="exists: pass resume=True"):
        jpgpe.optimize(s, sphere, jax.random.key(0), **kw)
    jpgpe.optimize(s, sphere, jax.random.key(0), resume=True, **kw)  # continuing is allowed
