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
from jpgpe.loop import checks, driver, programs
from jpgpe.tasks.rastrigin import rastrigin

BOX = (-5.12, 5.12)


def _fake_run(lengths, size, done=0):
    """run_segments with a Python segment function; returns the event log."""
    events = []

    def segment(carry, curves, start, seg_lengths, last):
        assert bool(last) == (int(start) + size == len(lengths))
        assert len(seg_lengths) == size
        np.testing.assert_array_equal(seg_lengths, lengths[start:start + size])
        events.append(("dispatch", int(start), int(start) + size))
        return types.SimpleNamespace(best_reward=np.zeros(1)), curves

    driver.run_segments(segment, None, None, np.asarray(lengths), size, done,
                        lambda seg: events.append(("done", seg.start, seg.stop)))
    return events


def test_next_segment_is_dispatched_before_the_host_waits_for_the_last():
    events = _fake_run([3] * 12, 2)
    kinds = [e[0] for e in events]
    assert kinds[:2] == ["dispatch", "dispatch"]  # one segment always queued ahead
    for i, e in enumerate(events):
        if e[0] == "done" and i + 1 < len(events) and events[i + 1][0] == "dispatch":
            # when segment k is reported, segment k + 1 is already dispatched
            assert any(d[0] == "dispatch" and d[1] == e[2] for d in events[:i])
    done = [e[1:] for e in events if e[0] == "done"]
    covered = [i for a, b in done for i in range(a, b)]
    assert covered == list(range(12))  # every chunk once, in order


@settings(max_examples=80, deadline=None)
@given(chunks=st.integers(1, 400), every=st.one_of(st.none(), st.integers(1, 30)),
       done=st.integers(0, 400))
def test_segments_are_equal_and_end_at_every_checkpoint(chunks, every, done):
    size = driver.segment_size(chunks, every)
    assert chunks % size == 0 and (every is None or every % size == 0)
    assert size <= max(1, chunks // driver.SEGMENTS)
    if every is None and chunks % driver.SEGMENTS == 0:
        assert size == chunks // driver.SEGMENTS  # as few segments as the cap allows
    stops = {e[2] for e in _fake_run([2] * chunks, size) if e[0] == "done"}
    checkpoints = {c for c in range(1, chunks + 1) if every and c % every == 0} | {chunks}
    assert checkpoints <= stops  # every checkpoint is handed to the host
    done = min(done, chunks - 1)
    size = driver.segment_size(chunks, every, done)  # a resume at any chunk count
    assert done % size == 0 and chunks % size == 0
    starts = [e[1] for e in _fake_run([2] * chunks, size, done) if e[0] == "done"]
    assert starts == list(range(done, chunks, size))


def test_a_resume_inside_a_segment_is_refused():
    with pytest.raises(ValueError, match="cannot start at chunk 3"):
        _fake_run([1] * 8, 2, done=3)


@pytest.mark.parametrize("updates,points", [(30, 4), (61, 9), (500, 200), (7, 7), (3, 10)])
def test_the_schedule_logs_the_promised_points_in_chunks_of_two_lengths(updates, points):
    lengths = checks.schedule(updates, points)
    assert len(lengths) == min(updates, points) and lengths.sum() == updates
    assert lengths.max() - lengths.min() <= 1 and lengths.min() == updates // len(lengths)


@pytest.mark.parametrize("segments", [1, 10**6])
def test_how_chunks_are_grouped_changes_no_result(monkeypatch, segments):
    s = jpgpe.SysMPGPE(10, BOX, num_pairs=2)
    kw = dict(num_evaluations=4 * 61, num_runs=3, num_log_points=9, progress=False)
    ref = jpgpe.optimize(s, rastrigin, jax.random.key(4), **kw)
    seen = []
    real = driver.run_segments

    def spy(segment, *args):
        def counted(carry, curves, start, lengths, last):
            seen.append(int(start))
            return segment(carry, curves, start, lengths, last)
        return real(counted, *args)

    monkeypatch.setattr(driver, "SEGMENTS", segments)
    monkeypatch.setattr(driver, "run_segments", spy)
    other = jpgpe.optimize(s, rastrigin, jax.random.key(4), **kw)
    assert seen == ([0] if segments == 1 else list(range(9)))  # grouped differently
    for field in ("best_reward", "best_params", "mean_reward", "center_reward", "best_so_far"):
        np.testing.assert_array_equal(getattr(ref, field), getattr(other, field))


def test_one_call_compiles_one_segment_program_for_chunks_of_two_lengths():
    s = jpgpe.PGPE(6, BOX)
    progs = programs.programs(s, rastrigin, 1.0, None, 2, 1)
    before = progs.segment._cache_size()
    res = jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=2 * 500, num_runs=2,
                         num_log_points=200, progress=False)
    assert len(res.evaluations) == 200 and res.evaluations[-1] == 1000
    assert sorted(set(np.diff(res.evaluations, prepend=0))) == [4, 6]  # 2 and 3 updates
    assert progs.segment._cache_size() == before + 1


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


def test_every_loop_program_of_a_function_is_compiled_for_run_independent_gpu_kernels(
        monkeypatch):
    """optimize's and optimize_together's programs go through programs.jit, which hands
    XLA COMPILER_OPTIONS (deterministic GPU kernels: one seed, one result; two default
    runs of Fig. 2 on one H100 gave different bits) -- except those of a stateful fitness
    (rollouts: MJX's scatters ran half as fast with them)."""
    from jpgpe.loop import together

    assert programs.COMPILER_OPTIONS == {"xla_gpu_deterministic_ops": True}
    lowered = programs.jit(lambda x: jnp.sin(x).sum()).lower(jnp.ones(3))
    options = getattr(getattr(lowered, "_lowering", None), "_compiler_options_kvs", None)
    if options is not None:  # what this jax records of the options it compiles with
        assert ("xla_gpu_deterministic_ops", True) in tuple(options)
    assert float(lowered.compile()(jnp.ones(3))) == pytest.approx(3 * np.sin(1.0))
    assert programs.jit(jnp.sin, deterministic=False).lower(1.0).compile()(0.0) == 0.0
    built = []

    def spy(fn, deterministic=True, **kw):
        built.append(deterministic)
        return jax.jit(fn, **kw)

    monkeypatch.setattr(programs, "jit", spy)
    programs.build(jpgpe.PGPE(3), rastrigin, 1.0, None, 2, 1)
    assert built == [True] * 4  # start, segment, center, end_center
    together._segment_program.__wrapped__((jpgpe.PGPE(3),), rastrigin, 1.0, (2,), 1)
    assert built == [True] * 5
    rollouts = types.SimpleNamespace(init_state=lambda key: (),  # a stateful fitness
                                     evaluate=lambda x, key, state: (x.sum(-1), state))
    programs.build(jpgpe.PGPE(3), rollouts, 1.0, None, 2, 1)
    assert built == [True] * 5 + [False] * 4
