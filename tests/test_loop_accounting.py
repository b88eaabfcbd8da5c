"""What ``optimize`` reports, against a record of every evaluation it made.

A stateful fitness records each batch it is given (with its own update counter) through a
host callback; the curves, the best sample, the non-finite count and the evaluations are
then recomputed from that record with NumPy and compared with the result. The record also
shows which updates a resumed run really does. Also: the fingerprint that guards a resume,
the progress bar, keys, warm starts, and the layouts of ``shard=`` in one process.
"""
from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.loop import driver, layouts
from jax.sharding import NamedSharding, PartitionSpec, SingleDeviceSharding

BOX = (-3.0, 3.0)


def sphere(x):
    return -jnp.sum((x - 0.5) ** 2, axis=-1)


class Stop(Exception):
    """Raised by the run that :func:`crash_after_first_checkpoint` interrupts."""


def crash_after_first_checkpoint(monkeypatch, path):
    """Make ``optimize`` raise :class:`Stop` right after it writes its first checkpoint to
    ``path`` (an interrupted run); returns the real ``driver.run_segments``."""
    real = driver.run_segments

    def run_segments(segment, carry, curves, lengths, size, done, on_done):
        def report(seg):
            on_done(seg)
            if os.path.exists(path):
                raise Stop
        return real(segment, carry, curves, lengths, size, done, report)

    monkeypatch.setattr(driver, "run_segments", run_segments)
    return real


class Recorder:
    """A stateful fitness that logs ``(updates done, params, values)`` of every call.

    ``values`` are ``scale * sphere`` with NaN wherever the first coordinate exceeds
    ``nan_above``.
    """

    def __init__(self, nan_above=np.inf, scale=1.0):
        self.nan_above, self.scale = nan_above, scale
        self.log = []

    def init_state(self, key):
        return jnp.zeros((), jnp.int32)

    def evaluate(self, params, key, state):
        values = jnp.where(params[:, 0] > self.nan_above, jnp.nan, self.scale * sphere(params))
        jax.debug.callback(self._record, state, params, values)
        return values, state + 1

    def _record(self, count, params, values):
        self.log.append((int(count), np.asarray(params), np.asarray(values)))

    def batches(self, size):
        """The recorded evaluations of ``size`` rows (a population, or the one-row centre),
        ordered by the update counter: ``{count: (params, values)}``."""
        jax.effects_barrier()
        got = {}
        for count, params, values in self.log:
            if params.shape[0] == size:
                assert count not in got, f"update {count} evaluated twice"
                got[count] = (params, values)
        return dict(sorted(got.items()))


@pytest.mark.parametrize("maximize,segments", [(True, 20), (False, 20), (True, 1)])
def test_curves_best_and_counts_equal_the_record_of_every_evaluation(monkeypatch, maximize,
                                                                    segments):
    """A stateful fitness gets each update's population and, as a fifth row, the centre
    of the state before it; the logged centre of a point is the centre after its chunk:
    the extra row of the next chunk's first update (in the next segment, where the chunk
    ends one: segments=20 gives one segment per chunk, segments=1 one for all 4), and for
    the last point one separate one-row evaluation."""
    monkeypatch.setattr(driver, "SEGMENTS", segments)
    s = jpgpe.SysMPGPE(3, BOX, num_components=3, num_pairs=2)  # 4 evaluations per update
    sign = 1.0 if maximize else -1.0
    fit = Recorder(nan_above=1.0, scale=sign)  # minimising |x - 0.5|²: the same search
    res = jpgpe.optimize(s, fit, jax.random.key(3), num_evaluations=4 * 30 + 3, num_runs=1,
                         num_log_points=4, maximize=maximize, progress=False)
    # 30 updates in 4 chunks of 7 or 8 (one compiled program): 7, 8, 7, 8
    np.testing.assert_array_equal(res.evaluations, [28, 60, 88, 120])
    updates = fit.batches(5)
    assert list(updates) == list(range(30))
    values = sign * np.stack([v[:4] for _, v in updates.values()])  # rewards, (30, 4)
    params = np.stack([p[:4] for p, _ in updates.values()])
    finite = np.isfinite(values)
    assert 0 < (~finite).sum() < finite.sum()  # the record has NaNs to count and to skip
    assert int(res.num_nonfinite[0]) == (~finite).sum()  # the centre rows are not counted
    ends = [7, 15, 22, 30]
    ranked = np.where(finite, values, -np.inf)
    best_so_far = [ranked[:e].max() for e in ends]
    np.testing.assert_allclose(res.best_so_far[0], sign * np.array(best_so_far), rtol=1e-6)
    per_update = [v[f].mean() if f.any() else 0.0 for v, f in zip(values, finite)]
    means = [np.mean(per_update[a:e]) for a, e in zip([0] + ends[:-1], ends)]
    np.testing.assert_allclose(res.mean_reward[0], sign * np.array(means), rtol=1e-5)
    u, i = np.unravel_index(np.argmax(ranked), ranked.shape)
    np.testing.assert_array_equal(res.best_params[0], params[u, i])
    assert res.best_reward[0] == pytest.approx(sign * ranked.max(), rel=1e-6)
    # the centre after each chunk: the next chunk's first update's fifth row; after the
    # last, one evaluation of its own
    alone = fit.batches(1)
    assert list(alone) == [30]
    seen = {e: (alone[e] if e in alone else (updates[e][0][4:], updates[e][1][4:]))
            for e in ends}
    np.testing.assert_allclose(res.center_reward[0], [seen[e][1][0] for e in ends], rtol=1e-6)
    np.testing.assert_allclose(seen[30][0][0], res.center_params[0], rtol=1e-6)
    for e in ends[:-1]:  # the fifth row is the centre of the state that update starts from
        np.testing.assert_allclose(updates[e][0][4], seen[e][0][0], rtol=1e-6)
    assert int(res.final_fitness_state[0]) == 30


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_one_nonfinite_row_per_update_counts_one_per_update(bad):
    """Row 0 of every population is non-finite, the other rows are 1: one count per update
    (the centre's one-row evaluation is also non-finite, and not counted), and the mean
    and best rewards are those of the finite rows."""
    def fitness(x):
        rows = jnp.arange(x.shape[0])
        return jnp.where(rows == 0, bad, 1.0 + 0.0 * x[:, 0])

    s = jpgpe.PGPE(3, BOX, num_pairs=2)  # 4 rows per update
    res = jpgpe.optimize(s, fitness, jax.random.key(0), num_evaluations=4 * 25, num_runs=3,
                         num_log_points=5, progress=False)
    np.testing.assert_array_equal(res.num_nonfinite, [25, 25, 25])
    np.testing.assert_array_equal(res.mean_reward, np.ones((3, 5)))
    np.testing.assert_array_equal(res.best_reward, [1.0, 1.0, 1.0])
    assert np.all(np.isfinite(res.best_params))


def test_a_resumed_run_evaluates_only_the_updates_after_its_checkpoint(tmp_path, monkeypatch):
    """Interrupted right after its first checkpoint (2 of 4 chunks, 15 of 30 updates), a
    resumed run evaluates updates 15..29 and nothing before, runs chunks 2 and 3 once each,
    and ends where an uninterrupted run ends. (One recorder, its log cleared between the
    calls: one fitness object, so the calls share their compiled programs.)"""
    s = jpgpe.SysMPGPE(3, BOX, num_components=3, num_pairs=2)
    path = os.path.join(tmp_path, "c.npz")
    kw = dict(num_evaluations=4 * 30, num_runs=2, num_log_points=4, progress=False,
              checkpoint_path=path, checkpoint_every=2)
    rec = Recorder()
    full = jpgpe.optimize(s, rec, jax.random.key(2), **{**kw, "checkpoint_path": None})

    real = crash_after_first_checkpoint(monkeypatch, path)
    with pytest.raises(Stop):
        jpgpe.optimize(s, rec, jax.random.key(2), **kw)
    jax.effects_barrier()

    chunks = []

    def counting(segment, *args):
        def counted(carry, curves, start, lengths, last):
            chunks.extend(range(int(start), int(start) + len(lengths)))
            return segment(carry, curves, start, lengths, last)
        return real(counted, *args)

    monkeypatch.setattr(driver, "run_segments", counting)
    rec.log.clear()
    resumed = jpgpe.optimize(s, rec, jax.random.key(2), resume=True, **kw)
    jax.effects_barrier()
    assert chunks == [2, 3]
    # every update after the checkpoint once per run, none before it
    counts = [c for c, p, _ in rec.log if p.shape[0] == 5]  # the population and the centre
    assert sorted(counts) == sorted(list(range(15, 30)) * 2)
    for field in ("best_so_far", "mean_reward", "center_reward", "best_params", "num_nonfinite"):
        np.testing.assert_array_equal(getattr(resumed, field), getattr(full, field), err_msg=field)
    for a, b in zip(jax.tree.leaves(resumed.final_state), jax.tree.leaves(full.final_state)):
        np.testing.assert_array_equal(a, b)
    # resuming a finished run evaluates nothing
    rec.log.clear()
    chunks.clear()
    jpgpe.optimize(s, rec, jax.random.key(2), resume=True, **kw)
    jax.effects_barrier()
    assert chunks == [] and not [1 for _, p, _ in rec.log if p.shape[0] == 5]


def test_bare_loop_passes_its_unroll_to_the_scan():
    """unroll is a speed knob: the compiled loop runs 12 updates in 3 iterations of 4."""
    s = jpgpe.PGPE(2, BOX)
    run = jpgpe.loop.bare_loop(s, sphere, 12, unroll=4)
    state = s.init(jax.random.key(0))
    text = jax.jit(run).lower(state, jax.random.key(1)).compile().as_text()
    assert '"known_trip_count":{"n":"3"}' in text


def test_the_best_sample_is_read_from_the_population_the_fitness_saw():
    """The tracking reads the best row through an optimization barrier on the population
    (else XLA recomputes it from the means inside the tell's fusion and, on a GPU, copies
    the means every update); the barrier's operand is the population itself."""
    from jpgpe.loop import steps

    s = jpgpe.PGPE(3, BOX)
    chunk = steps.make_chunk(s, sphere, 1.0, base=2)
    carry = steps.Carry(s.init(jax.random.key(0)), jax.random.key(1), jnp.float32(-jnp.inf),
                        jnp.full(3, jnp.nan), jnp.int32(0))
    jaxpr = jax.make_jaxpr(chunk)(carry, 2)
    barrier_shapes = [str(v.aval) for eq in _equations(jaxpr.jaxpr)
                      if eq.primitive.name == "optimization_barrier" for v in eq.invars]
    assert barrier_shapes == [f"float32[{s.population_size},3]"]


def _equations(jaxpr):
    """Every equation of ``jaxpr`` and of the jaxprs nested in it."""
    for eq in jaxpr.eqns:
        yield eq
        for v in eq.params.values():
            inner = getattr(v, "jaxpr", None)
            if inner is not None and hasattr(inner, "eqns"):
                yield from _equations(inner)


def test_a_warm_start_must_be_a_result():
    s = jpgpe.PGPE(2, BOX)
    with pytest.raises(TypeError, match="warm_start must be the OptimizeResult of an earlier "
                                        "optimize call, got dict"):
        jpgpe.optimize(s, sphere, jax.random.key(0), num_evaluations=20, progress=False,
                       warm_start={"best_reward": 1.0})


class FakeBar:
    """Stands in for tqdm: records what the progress bar is told."""

    made = []

    def __init__(self, total, initial, **kw):
        self.total, self.initial, self.kw, self.updates, self.postfix = total, initial, kw, [], []
        self.n, self.resets = initial, []
        FakeBar.made.append(self)

    def update(self, n):
        self.updates.append(n)
        self.n += n

    def reset(self):
        self.resets.append(self.n)
        self.n = 0

    def set_postfix(self, refresh=True, **kw):
        self.postfix.append((kw, refresh))

    def write(self, text, file=None):
        self.postfix.append((text, None))

    def close(self):
        pass


class NoFetch:
    """Best rewards that fail if the host fetches them."""

    def __array__(self, *args, **kwargs):
        raise AssertionError("fetched the best rewards while the bar was not due to redraw")


def test_the_best_value_is_fetched_only_when_the_bar_redraws():
    """Between redraws (tqdm's mininterval) a segment's best rewards stay on the device;
    the first and the last segment always show theirs."""
    import time

    from jpgpe.loop import progress

    bar = progress.Progress("PGPE", np.array([10, 20, 30, 40]), 0, 1.0, enabled=True)
    try:
        bar.advance(1, np.array([1.0, 3.0]))  # the first: shown
        bar.bar.mininterval, bar.bar.last_print_t = 60.0, time.time()
        bar.advance(2, NoFetch())
        bar.advance(3, NoFetch())  # not due: not fetched
        bar.advance(4, np.array([5.0, 2.0]))  # the last: shown
        assert bar.bar.postfix == "best=5"
        bar.bar.last_print_t = time.time() - 61.0
        bar.last = 30
        with pytest.raises(AssertionError, match="fetched"):
            bar.advance(3, NoFetch())  # due again: fetched
    finally:
        bar.close()


def test_the_progress_bar_counts_evaluations_per_run_and_shows_the_best(monkeypatch, tmp_path):
    from jpgpe.loop import progress

    monkeypatch.setattr(progress, "tqdm", FakeBar)
    s = jpgpe.PGPE(3, BOX, num_pairs=2)
    fit = Recorder(scale=-1.0)  # minimise |x - 0.5|²
    kw = dict(num_evaluations=4 * 30, num_runs=2, num_log_points=4, maximize=False)
    res = jpgpe.optimize(s, fit, jax.random.key(0), progress=True, **kw)
    bar, = FakeBar.made
    assert bar.total == 120 and bar.kw["unit"] == "eval"
    assert bar.kw["postfix"] == "compiling…" and bar.resets == [0]
    # the first segment (compiled, then run) restarts the bar's clock at its count, 28
    assert bar.initial == 28 and bar.n == 120
    assert 28 + sum(bar.updates) == 120 and all(n > 0 for n in bar.updates)
    # every update ends at a chunk boundary: 28, 60, 88 or 120 evaluations
    assert set(28 + np.cumsum(bar.updates)) <= {28, 60, 88, 120}
    (last, refresh) = bar.postfix[-1]
    assert refresh is False and last == {"best": f"{res.best_reward.min():.6g}"}
    assert float(last["best"]) > 0  # in fitness units, not the negated rewards
    # a resumed run's bar starts where the checkpoint left off
    FakeBar.made.clear()
    path = os.path.join(tmp_path, "c.npz")
    jpgpe.optimize(s, fit, jax.random.key(0), progress=False, checkpoint_path=path, **kw)
    jpgpe.optimize(s, fit, jax.random.key(0), progress=True, checkpoint_path=path, resume=True,
                   **kw)
    bar = FakeBar.made[-1]
    assert (bar.total, bar.initial, sum(bar.updates)) == (120, 120, 0)
    assert any("resumed at 120 evaluations per run" in str(t) for t, _ in bar.postfix)


def test_a_checkpoint_is_resumed_only_by_the_same_run(tmp_path):
    """Each part of the fingerprint on its own: a run that differs only in it is refused,
    by name, instead of continuing someone else's run."""
    path = os.path.join(tmp_path, "c.npz")
    s = jpgpe.SysMPGPE(3, BOX, num_components=2)
    kw = dict(num_evaluations=20, num_log_points=2, progress=False, checkpoint_path=path)
    jpgpe.optimize(s, sphere, jax.random.key(5), **kw)
    cases = [  # (strategy, fitness, key, the fingerprint entry named)
        (jpgpe.SysMPGPE(3, (-2.0, 2.0), num_components=2), sphere, 5,
         "strategy SysMPGPE vs SysMPGPE: checkpoint has {'init_interval': [-3.0, 3.0]}, "
         "this run has {'init_interval': [-2.0, 2.0]}"),
        (s, lambda x, key: sphere(x), 5, "fitness: checkpoint has 'plain', this run has 'keyed'"),
        (s, sphere, 6, "key: checkpoint has [0, 5], this run has [0, 6]"),
    ]
    for strategy, fitness, seed, named in cases:
        with pytest.raises(jpgpe.CheckpointError, match="belongs to a different run") as err:
            jpgpe.optimize(strategy, fitness, jax.random.PRNGKey(seed), resume=True, **kw)
        assert named in str(err.value), str(err.value)
    # the same run resumes (here: a finished one, nothing left to do)
    again = jpgpe.optimize(s, sphere, jax.random.PRNGKey(5), resume=True, **kw)
    assert again.evaluations[-1] == 20


def test_static_options_away_from_their_defaults_are_in_the_fingerprint(tmp_path):
    """A mixture strategy that differs only in a static option (σ rule, initial σ, a
    post-step transform) does not resume another's checkpoint; the error names it."""
    path = os.path.join(tmp_path, "c.npz")
    kw = dict(num_evaluations=8, num_log_points=1, progress=False, checkpoint_path=path)
    base = jpgpe.SysMPGPE(3, BOX, num_components=2)
    jpgpe.optimize(base, sphere, jax.random.key(1), **kw)
    assert repr(base) == "SysMPGPE(num_params=3, init_interval=(-3.0, 3.0), num_components=2)"
    others = [(jpgpe.SysMPGPE(3, BOX, num_components=2, **{option: value}), named)
              for option, value, named in (
                  ("sigma_positive_only", False, "'sigma_positive_only': False"),
                  ("init_std", 0.5, "'init_std': 0.5"))]
    others.append((jpgpe.transforms.chain(base, jpgpe.transforms.prune(0.1)),
                   "'transforms': [{'type': 'Prune', 'threshold': 0.1}]"))
    for other, named in others:
        with pytest.raises(jpgpe.CheckpointError, match="belongs to a different run") as err:
            jpgpe.optimize(other, sphere, jax.random.key(1), resume=True, **kw)
        assert named in str(err.value), (other, str(err.value))


def test_keys_may_be_given_as_raw_uint32_data():
    from jpgpe.loop import keys

    raw = np.array([0, 5], np.uint32)  # what jax.random.PRNGKey(5) holds
    np.testing.assert_array_equal(keys.raw_key(raw), [0, 5])
    assert isinstance(keys.raw_key(raw), jax.Array)
    s = jpgpe.PGPE(2, BOX)
    kw = dict(num_evaluations=8, num_runs=2, num_log_points=1, progress=False)
    a = jpgpe.optimize(s, sphere, raw, **kw)
    b = jpgpe.optimize(s, sphere, jax.random.key(5), **kw)
    np.testing.assert_array_equal(a.best_params, b.best_params)
    for bad, shape in ((np.zeros(3, np.uint32), r"uint32\(3,\)"), ([0, 5], r"int32\(2,\)"),
                       (np.zeros(2, np.float32), r"float32\(2,\)"),
                       (np.zeros((3, 2), np.uint32), r"uint32\(3, 2\)")):
        with pytest.raises(TypeError, match=r"^key must be one PRNG key \(jax.random.key or "
                                            r"PRNGKey\) or num_runs of them, got " + shape):
            keys.raw_key(bad, num_runs=2)


def test_bad_loop_arguments_are_named_in_the_error():
    s = jpgpe.PGPE(3, BOX, num_pairs=5)
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="num_log_points must be an integer >= 1, got 0"):
        jpgpe.optimize(s, sphere, key, num_evaluations=100, num_log_points=0)
    with pytest.raises(ValueError, match="checkpoint_every must be an integer >= 1, got 0"):
        jpgpe.optimize(s, sphere, key, num_evaluations=100, checkpoint_every=0)
    with pytest.raises(ValueError, match=r"fitness_fn must map a \(10, 3\) batch to shape "
                                         r"\(10,\) \(one reward per parameter vector\), "
                                         r"got \(10, 3\)"):
        jpgpe.optimize(s, lambda x: x, key, num_evaluations=100)


def test_a_warm_start_keeps_the_hyperparameters_of_the_runs_it_continues():
    s = jpgpe.SysMPGPE(3, BOX, num_components=2)
    hp = s.default_hyperparams()._replace(lr_mu=np.array([0.05, 0.3]))
    kw = dict(num_runs=2, num_log_points=2, progress=False)
    first = jpgpe.optimize(s, sphere, jax.random.key(1), num_evaluations=20, hyperparams=hp, **kw)
    rest = jpgpe.optimize(s, sphere, jax.random.key(1), num_evaluations=20, warm_start=first, **kw)
    np.testing.assert_array_equal(rest.hyperparams.lr_mu, [0.05, 0.3])
    np.testing.assert_array_equal(rest.final_state.hyperparams.lr_mu, np.float32([0.05, 0.3]))


def test_known_optimum_and_max_reward_together_are_refused():
    s = jpgpe.SysMPGPE(3, BOX, max_reward=0.0)
    with pytest.raises(ValueError, match=r"^give the known optimum once: known_optimum= \(in "
                                        r"fitness units\) or the strategy's max_reward"):
        jpgpe.optimize(s, sphere, jax.random.key(0), num_evaluations=20, known_optimum=0.0,
                       progress=False)


def test_fitness_values_are_cast_to_the_strategys_dtype():
    """A fitness of another float width (or integer) than the strategy's (JAX's default
    float): rewards in the strategy's dtype, so the carried best reward keeps it."""
    for x64, dtype, other in ((False, np.float32, jnp.int32), (True, np.float64, jnp.float32),
                              (True, np.float64, jnp.int32)):
        with jax.enable_x64(x64):
            s = jpgpe.PGPE(2, BOX)
            assert np.dtype(s.dtype) == dtype
            fn = lambda x: jnp.round(10 * x[:, 0] - jnp.sum(x**2, -1)).astype(other)  # noqa: E731
            res = jpgpe.optimize(s, fn, jax.random.key(0), num_evaluations=20, num_runs=2,
                                 num_log_points=2, progress=False)
            assert res.best_reward.dtype == dtype
            assert np.asarray(res.final_state.best_reward).dtype == dtype


def test_the_kinds_of_fitness_are_named():
    from jpgpe.loop import fitness

    plain = fitness.as_fitness(sphere)
    keyed = fitness.as_fitness(lambda x, key: sphere(x))
    stateful = fitness.as_fitness(Recorder())
    assert [f.kind for f in (plain, keyed, stateful)] == ["plain", "keyed", "stateful"]
    assert [f.uses_key for f in (plain, keyed, stateful)] == [False, True, True]
    x = jnp.ones((2, 3))
    np.testing.assert_array_equal(plain.evaluate(x, None, ())[0], sphere(x))
    assert plain.init_state(jax.random.key(0)) == () == keyed.init_state(jax.random.key(0))


# -- optimize(shard=...) in one process on one device: where the carry is placed, and the
# size checks for any device count (several devices, in subprocesses: test_sharding.py)

def test_each_layout_places_the_final_state_as_it_says():
    s = jpgpe.SysMPGPE(3, (-1.0, 1.0), num_components=2, num_pairs=2)
    kw = dict(num_evaluations=40, num_runs=2, num_log_points=2, progress=False)
    plain = jpgpe.optimize(s, sphere, jax.random.key(0), **kw)
    for leaf in jax.tree.leaves(plain.final_state):
        assert isinstance(leaf.sharding, SingleDeviceSharding)
    for shard, spec in (("runs", PartitionSpec("runs")), ("pairs", PartitionSpec())):
        res = jpgpe.optimize(s, sphere, jax.random.key(0), shard=shard, **kw)
        for leaf in jax.tree.leaves(res.final_state):
            assert isinstance(leaf.sharding, NamedSharding), shard
            assert leaf.sharding.mesh.axis_names == (shard,)
        # the mixture keeps the carry's spec (XLA may drop it for the small leaves)
        for leaf in res.final_state.mixture:
            assert leaf.sharding.spec == spec, (shard, leaf.sharding.spec)
        # one device: the same numbers as no layout
        np.testing.assert_array_equal(res.best_params, plain.best_params)


def test_layouts_check_the_sizes_for_any_device_count():
    s = jpgpe.SysMPGPE(3, num_components=2, num_pairs=6)  # 12 rows, 6 pairs
    layouts.check_layout(None, s, 3, 4)  # no layout, nothing to divide
    layouts.check_layout("runs", s, 8, 4)
    layouts.check_layout("pairs", s, 3, 3)  # 12 rows and 6 pairs over 3 devices
    layouts.check_layout("pairs", s, 3, 2)
    with pytest.raises(ValueError, match=r"^shard='runs' needs num_runs divisible by the 4 "
                                        r"local devices, got 6$"):
        layouts.check_layout("runs", s, 6, 4)
    with pytest.raises(ValueError, match=r"^shard='pairs' needs the population axis divisible "
                                        r"by the 5 local devices, got 12 per update; use a "
                                        r"multiple of 5, or shard='runs' or None$"):
        layouts.check_layout("pairs", s, 5, 5)
    with pytest.raises(ValueError, match="pairs axis divisible by the 4 local devices, got 6"):
        layouts.check_layout("pairs", s, 4, 4)
    with pytest.raises(ValueError, match=r"^shard must be None, 'runs' or 'pairs', got 'rows'$"):
        layouts.check_layout("rows", s, 4, 1)
    # the real device count goes into the check: with one device everything divides
    for shard in ("runs", "pairs"):
        assert isinstance(layouts.make_layout(shard, s, 3), layouts.Layout)


def test_pairs_layout_splits_only_the_ask_state_leaves_with_an_axis():
    """``shard="pairs"`` constrains the population and each ask-state leaf whose axis is
    named; a leaf whose axis is None (not indexed by sample) stays whole; a wrong-length
    axes tree is refused. (On several devices: tests/test_sharding.py.)"""
    class WithShared(jpgpe.PGPE):
        def ask_state_axes(self, ask_state):
            return {"noise": "pairs", "shared": None}

    constrained = []
    place = layouts._split_ask(WithShared(2), lambda x: constrained.append(x.shape) or -x)
    pop, ask = place(jnp.ones((4, 2)), {"noise": jnp.ones((2, 2)), "shared": jnp.ones(3)})
    assert constrained == [(2, 2), (4, 2)]
    np.testing.assert_array_equal(pop, -np.ones((4, 2)))
    np.testing.assert_array_equal(ask["shared"], np.ones(3))
    np.testing.assert_array_equal(ask["noise"], -np.ones((2, 2)))

    class Short(jpgpe.PGPE):
        def ask_state_axes(self, ask_state):
            return {"noise": "pairs"}

    with pytest.raises(ValueError, match=r"^Short.ask_state_axes must give one axis name "
                                         r"\(or None\) per ask-state leaf$"):
        layouts._split_ask(Short(2), lambda x: x)(jnp.ones((4, 2)), {"a": jnp.ones(2),
                                                                     "b": jnp.ones(2)})
