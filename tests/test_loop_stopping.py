"""``optimize``'s ``callback`` and ``stop_when``: host-side hooks between segments that end a
call early without changing the compiled loop or any point logged before the stop."""
from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.loop import driver, programs, stopping

BOX = (-5.12, 5.12)
STRATEGY = jpgpe.PGPE(4, BOX, num_pairs=2)  # 4 evaluations per update
BUDGET = 4 * 400  # 400 updates, 40 points: 20 segments of 2 chunks


def sphere(x):
    return -jnp.sum((x - 0.5) ** 2, axis=-1)


class Sphere:
    """``sphere`` as a stateful fitness (counts its calls), whose centre evaluations the
    loop takes from the next update's batch."""

    def init_state(self, key):
        return jnp.zeros((), jnp.int32)

    def evaluate(self, params, key, state):
        return sphere(params), state + 1

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, Sphere)


def run(fitness=sphere, **kw):
    kw = {"num_evaluations": BUDGET, "num_runs": 3, "num_log_points": 40, "progress": False,
          **kw}
    return jpgpe.optimize(STRATEGY, fitness, jax.random.key(0), **kw)


@pytest.fixture(scope="module")
def full():
    return run()


def test_the_call_ends_once_every_run_reaches_the_target(full):
    target = float(np.min(full.best_so_far[:, 11]))  # the slowest run reaches it at point 11
    res = run(stop_when=target)
    k = len(res.evaluations)
    assert k < 40 and k % 2 == 0  # ends at a segment boundary, before the budget
    first = full.evaluations_to(target)
    assert first.max() in full.evaluations[k - 2:k]  # the last run got there in that segment
    np.testing.assert_array_equal(res.evaluations_to(target), first)
    for name in ("mean_reward", "center_reward", "best_so_far"):  # the same points as far
        np.testing.assert_array_equal(getattr(res, name), getattr(full, name)[:, :k])
    np.testing.assert_array_equal(res.best_reward, full.best_so_far[:, k - 1])
    assert np.all(res.best_reward >= target)


def test_an_unreached_target_changes_nothing(full):
    res = run(stop_when=1.0)  # above the maximum 0
    for a, b in zip(jax.tree.leaves(res[:10]), jax.tree.leaves(full[:10])):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.isinf(res.evaluations_to(1.0)))


def test_minimising_stops_at_or_below_the_target():
    res = run(lambda x: -sphere(x), maximize=False, stop_when=0.5)
    assert len(res.evaluations) < 40 and np.all(res.best_reward <= 0.5)
    assert np.all(res.evaluations_to(0.5) <= res.evaluations[-1])


def test_a_callback_sees_every_point_so_far_and_can_stop_the_call(full):
    seen = []

    def callback(log):
        seen.append(log)
        return len(seen) == 3

    res = run(callback=callback)
    assert [len(log.evaluations) for log in seen] == [2, 4, 6]
    assert isinstance(seen[0], stopping.LogPoints)
    np.testing.assert_array_equal(seen[-1].best_so_far, full.best_so_far[:, :6])
    np.testing.assert_array_equal(seen[-1].center_reward, full.center_reward[:, :6])
    np.testing.assert_array_equal(res.evaluations, full.evaluations[:6])


def test_a_stateful_fitness_stopped_early_still_logs_its_last_centre():
    res = run(Sphere(), callback=lambda log: len(log.evaluations) == 4)
    assert res.center_reward.shape == (3, 4) and np.all(np.isfinite(res.center_reward))
    np.testing.assert_allclose(res.center_reward[:, -1], sphere(res.center_params), rtol=1e-6)


def test_the_hooks_compile_nothing_new(full):
    progs = programs.programs(STRATEGY, sphere, 1.0, None, 3, 1)
    before = progs.segment._cache_size()
    run(callback=lambda log: None, stop_when=1.0)
    assert progs.segment._cache_size() == before


def test_a_stopped_run_resumes_to_the_same_result(tmp_path, monkeypatch):
    path = str(tmp_path / "ckpt.npz")
    target = -0.05
    res = run(stop_when=target, checkpoint_path=path, checkpoint_every=7)
    assert len(res.evaluations) % 7  # the stop is not a checkpoint of the interval
    calls = []
    monkeypatch.setattr(driver, "run_segments", lambda *a: calls.append(a))
    again = run(stop_when=target, checkpoint_path=path, checkpoint_every=7, resume=True)
    assert calls == []  # the checkpoint is the stop: nothing runs
    np.testing.assert_array_equal(again.best_so_far, res.best_so_far)
    np.testing.assert_array_equal(again.center_params, res.center_params)


def test_the_driver_drops_the_segment_dispatched_ahead_of_a_stop():
    log = []

    def segment(carry, curves, start, lengths, last):
        log.append(int(start))
        return types.SimpleNamespace(best_reward=np.zeros(1), start=int(start)), curves

    carry, _, done = driver.run_segments(segment, None, None, np.ones(10), 2, 0,
                                         lambda seg: seg.stop == 4)
    assert done == 4 and carry.start == 2  # the carry after chunks 0..3
    assert log == [0, 2, 4]  # chunk 4's segment was dispatched ahead, then dropped


@pytest.mark.parametrize("kw,error,match", [
    ({"stop_when": float("nan")}, ValueError, "stop_when must be a finite number"),
    ({"stop_when": [1.0, 2.0]}, ValueError, "or 3 numbers"),
    ({"callback": 3}, TypeError, "callback must be callable"),
    ({"callback": lambda log: "yes"}, TypeError, "None \\(go on\\) or a bool"),
])
def test_bad_hooks_are_refused(kw, error, match):
    with pytest.raises(error, match=match):
        run(num_evaluations=4 * 40, **kw)
