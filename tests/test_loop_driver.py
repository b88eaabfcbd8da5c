"""``optimize``'s host side: segments dispatched ahead, grouping-independent results, and
compiled programs reused across calls."""
from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import jpgpe
from jpgpe.loop import driver, programs
from jpgpe.tasks.rastrigin import rastrigin

BOX = (-5.12, 5.12)


def _fake_run(schedule, done=0, boundary=None, size_of=None):
    """run_segments with a Python segment function; returns the event log."""
    events = []

    def segment(length, carry, curves, start, stop):
        assert all(schedule[i] == length for i in range(start, stop))
        events.append(("dispatch", start, stop))
        return types.SimpleNamespace(best_reward=np.zeros(1)), curves

    boundary = boundary or (lambda start: len(schedule))
    driver.run_segments(segment, None, None, schedule, done, boundary,
                        lambda seg: events.append(("done", seg.start, seg.stop)))
    return events


def test_next_segment_is_dispatched_before_the_host_waits_for_the_last():
    events = _fake_run([3] * 12 + [1])
    kinds = [e[0] for e in events]
    assert kinds[:2] == ["dispatch", "dispatch"]  # one segment always queued ahead
    for i, e in enumerate(events):
        if e[0] == "done" and i + 1 < len(events) and events[i + 1][0] == "dispatch":
            # when segment k is reported, segment k + 1 is already dispatched
            assert any(d[0] == "dispatch" and d[1] == e[2] for d in events[:i])
    done = [e[1:] for e in events if e[0] == "done"]
    covered = [i for a, b in done for i in range(a, b)]
    assert covered == list(range(13))  # every chunk once, in order


@settings(max_examples=60, deadline=None)
@given(full=st.integers(1, 40), rest=st.booleans(), every=st.integers(1, 9),
       done=st.integers(0, 40))
def test_segments_end_at_checkpoints_and_at_the_chunk_length_change(full, rest, every, done):
    schedule = [5] * full + ([2] if rest else [])
    done = min(done, len(schedule) - 1)
    boundary = lambda start: min((start // every + 1) * every, len(schedule))  # noqa: E731
    events = _fake_run(schedule, done, boundary)
    stops = [e[2] for e in events if e[0] == "done"]
    starts = [e[1] for e in events if e[0] == "done"]
    assert starts[0] == done and stops[-1] == len(schedule)
    checkpoints = {c for c in range(done + 1, len(schedule) + 1) if c % every == 0}
    assert checkpoints <= set(stops)  # every checkpoint is handed to the host
    if rest:
        assert len(schedule) - 1 in starts  # the shorter last chunk is a segment of its own


def test_segment_size_grows_at_most_twofold_toward_the_target():
    assert driver.next_size(4, 4, 1e-6) == 8
    assert driver.next_size(4, 4, 100.0) == 1
    target = driver.TARGET_SECONDS
    assert driver.next_size(100, 50, target / 2) == 100  # 100 chunks take about the target


@pytest.mark.parametrize("target", [1e-9, 1e9])
def test_how_chunks_are_grouped_changes_no_result(monkeypatch, target):
    s = jpgpe.SysMPGPE(10, BOX, num_pairs=2)
    kw = dict(num_evaluations=4 * 61, num_runs=3, num_log_points=9, progress=False)
    ref = jpgpe.optimize(s, rastrigin, jax.random.key(4), **kw)
    seen = []
    real = driver.run_segments

    def spy(segment, *args):
        def counted(length, carry, curves, start, stop):
            seen.append((start, stop))
            return segment(length, carry, curves, start, stop)
        return real(counted, *args)

    monkeypatch.setattr(driver, "TARGET_SECONDS", target)
    monkeypatch.setattr(driver, "run_segments", spy)
    other = jpgpe.optimize(s, rastrigin, jax.random.key(4), **kw)
    assert (len(seen) == 9) if target < 1 else (len(seen) < 9)  # grouped differently
    for field in ("best_reward", "best_params", "mean_reward", "center_reward", "best_so_far"):
        np.testing.assert_array_equal(getattr(ref, field), getattr(other, field))


def test_a_second_call_compiles_nothing_and_a_new_fitness_compiles_afresh():
    traces = []

    def fitness(x):
        traces.append(x.shape)  # runs once per trace (the eval_shape check, the programs)
        return rastrigin(x)

    s = jpgpe.PGPE(8, BOX)
    kw = dict(num_evaluations=2 * 30, num_runs=2, num_log_points=4, progress=False)
    first = jpgpe.optimize(s, fitness, jax.random.key(0), **kw)
    n_first = len(traces)
    second = jpgpe.optimize(s, fitness, jax.random.key(1), **kw)
    assert len(traces) == n_first  # nothing traced (so nothing compiled) again
    assert not np.array_equal(first.best_params, second.best_params)  # a new key was used
    again = jpgpe.optimize(s, lambda x: fitness(x), jax.random.key(1), **kw)
    assert len(traces) >= 2 * n_first  # a new function object: traced and compiled again
    np.testing.assert_array_equal(again.best_params, second.best_params)


def test_unhashable_fitness_objects_still_run():
    class Fitness:
        __hash__ = None

        def __call__(self, x):
            return jnp.sum(x, axis=-1)

    s = jpgpe.PGPE(4, BOX)
    res = jpgpe.optimize(s, Fitness(), jax.random.key(0), num_evaluations=20, num_runs=2,
                         progress=False)
    assert res.best_reward.shape == (2,)
    with pytest.raises(TypeError):
        programs._cached(s, Fitness(), 1.0, None, 2, 1)


def test_a_cached_configuration_checks_its_fitness_once(monkeypatch):
    from jpgpe.loop import fitness

    calls = []
    real = fitness.check
    monkeypatch.setattr(fitness, "check", lambda *a: calls.append(a) or real(*a))
    s = jpgpe.PGPE(5, BOX)

    def f(x):
        return rastrigin(x)

    for seed in range(3):
        jpgpe.optimize(s, f, jax.random.key(seed), num_evaluations=8, progress=False)
    assert len(calls) == 1
