"""The benchmarks still run (tiny sizes, their ``main`` in this process; ``python -m`` for
the one that imports an archived jpgpe and in the evidence command), write what the committed
JSON files hold, and the alternatives they time compute the same thing."""

import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks import bench_paper_protocol, common, microbench
from jpgpe.tasks.rastrigin import rastrigin
from tests.conftest import fast_compile

ROOT = Path(__file__).resolve().parent.parent


def _bench(tmp_path, module, *argv, process=False):
    """``benchmarks.<module>.main([..., "--out", tmp/out.json])`` (with ``process``: ``python
    -m benchmarks.<module> ...``); its JSON."""
    out = tmp_path / "out.json"
    argv = [*argv, "--out", str(out)]
    if process:
        proc = subprocess.run([sys.executable, "-m", f"benchmarks.{module}", *argv],
                              cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    else:
        importlib.import_module(f"benchmarks.{module}").main(argv)
    return _checked(json.loads(out.read_text()))


def _checked(data):
    """A benchmark's JSON, once it names the benchmark and this machine."""
    assert data["benchmark"]
    machine = data["machine"]
    assert machine["backend"] == jax.default_backend() and machine["cpu_model"]
    assert machine["cpu_usable"] >= 1 and machine["versions"]["jax"] == jax.__version__
    return data


def _finite_ratio(r):
    assert set(r) == {"median", "q1", "q3"}
    assert all(math.isfinite(v) and v > 0 for v in r.values())
    assert r["q1"] <= r["median"] <= r["q3"]


def test_accumulation_formulations_agree_with_a_loop():
    c = np.asarray(jax.random.randint(jax.random.key(0), (40, 7), 0, microbench.K))
    g = np.asarray(jax.random.normal(jax.random.key(1), (40, 7)))
    want = np.zeros((microbench.K, 7))
    for p in range(40):
        for i in range(7):
            want[c[p, i], i] += g[p, i]
    for name, fn in microbench.ACCUMULATE.items():
        np.testing.assert_allclose(np.asarray(fn(c, g)), want, rtol=1e-5, atol=1e-5, err_msg=name)


def test_write_and_gather_variants_give_the_library_update():
    """microbench write: the scatter write and each gather change the program, not the maths."""
    from jpgpe import platforms

    forms = dict(platforms.TAKE_COMPONENTS)
    s = common.strategy("SysMPGPE", 12, rates="standard")
    states, keys = common.init_states(s, jax.random.key(2), 3)
    want = jax.jit(common.bare_runs(s, rastrigin, 10))(states, keys)
    for form, strategy in (("gather", microbench.scatter_write(s)), ("one_hot", s)):
        def run(states, keys, strategy=strategy, form=form):
            with microbench.take_components_as(form):
                return common.bare_runs(strategy, rastrigin, 10)(states, keys)
        lowered = jax.jit(run).lower(states, keys)
        assert ("gather" in lowered.as_text()) == (form == "gather")
        assert ("scatter" in lowered.as_text()) == (strategy is not s)
        got = lowered.compile()(states, keys)
        for a, b in zip(jax.tree.leaves(got.mixture), jax.tree.leaves(want.mixture)):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6, err_msg=form)
    assert platforms.TAKE_COMPONENTS == forms  # restored


def test_prune_variants_differ_in_program_not_in_maths():
    """microbench prune: the strategy with the transform prune(0.0) chained has the pruning
    step (more reductions), the default has none, and at threshold 0 both give the same
    update (to float rounding: the transform renormalises π once more)."""
    variants = microbench.prune_variants(5)
    states, keys = common.init_states(microbench.write_strategy(), jax.random.key(3), 2)
    lowered = [jax.jit(f).lower(keys, states) for f in variants.values()]
    assert lowered[0].as_text().count("reduce") > lowered[1].as_text().count("reduce")
    with_prune, without = (lw.compile()(keys, states) for lw in lowered)
    for a, b in zip(jax.tree.leaves(with_prune), jax.tree.leaves(without)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


def test_scan_and_chunk_loops_do_the_same_updates():
    """bench_paper_protocol times the bare loop and optimize's chunk on the same updates."""
    s = common.strategy("SysMPGPE", 6)
    key = jax.random.key(4)
    scan, scan_args = bench_paper_protocol.compiled_loop("scan", s, rastrigin, 7, 2, key)
    chunk, chunk_args = bench_paper_protocol.compiled_loop("chunk", s, rastrigin, 7, 2, key)
    by_scan = jax.jit(scan)(*scan_args)
    carry, (means, center_values) = jax.jit(chunk)(*chunk_args)
    for a, b in zip(jax.tree.leaves(by_scan), jax.tree.leaves(carry.state)):
        np.testing.assert_array_equal(a, b)
    assert means.shape == center_values.shape == (2,)


def test_strategies_take_the_presets():
    from experiments import paper

    s = common.strategy("SysMPGPE", 5)
    assert s.num_components == paper.NUM_COMPONENTS and s.num_pairs == 1
    assert s.init_interval == paper.RASTRIGIN_INTERVAL
    hp = s.default_hyperparams()
    assert (hp.lr_mu, hp.lr_sigma, hp.lr_pi) == tuple(paper.FIG2_RATES.values())
    assert common.strategy("MPGPE", 5).default_hyperparams().lr_mu == paper.FIG2_MPGPE_RATES["lr_mu"]
    assert common.strategy("PGPE", 5, rates="standard", num_pairs=3).population_size == 6


def test_microbench_and_large_batch_write_positive_timings(tmp_path):
    data = _bench(tmp_path, "microbench", "cos", "--quick", "--updates", "8", "--repeats", "1")
    rows = data["results"]["cos"]
    assert len(rows) == 3 and all(r["us_per_update"] > 0 for r in rows)
    data = _bench(tmp_path, "bench_large_batch", "--quick", "--pairs", "10", "--dims", "20",
                  "--repeats", "1", "--work", "1e4", "--copy-elements", str(1 << 16))
    assert {r["strategy"] for r in data["rows"]} == {"PGPE", "SysMPGPE"}
    for r in data["rows"]:
        assert r["us_per_update"] > 0 and math.isfinite(r["fraction_of_draw_rate"])
    assert data["copy_bandwidth"]["GB_per_s"] > 0


def test_paper_protocol_chunk(tmp_path):
    data = _bench(tmp_path, "bench_paper_protocol", "--quick", "--loops", "chunk",
                  "--evals", "8", "--runs", "2", "--dim", "10", "--repeats", "1",
                  "--strategies", "PGPE,SysMPGPE")
    rows = {r["strategy"]: r for r in data["rows"]}
    assert set(rows) == {"PGPE", "SysMPGPE"} and {r["loop"] for r in data["rows"]} == {"chunk"}
    for r in rows.values():
        assert r["updates"] == 4 and r["compile_s"] > 0 and r["median_s"] > 0
        assert math.isfinite(r["vs_PGPE"]) and r["vs_PGPE"] > 0
    assert rows["PGPE"]["vs_PGPE"] == 1.0


def test_rl_counts_every_simulated_step(tmp_path):
    # an environment that does not load is skipped, the others still run (a simulator the
    # pendulum does not have fails as an unknown Playground name does, without its import)
    data = _bench(tmp_path, "bench_rl", "--quick", "--envs", "pendulum-analytic,pendulum-nosuch",
                  "--pairs", "2", "--updates", "3", "--episode-length", "7", "--repeats", "1")
    (row,) = data["rows"]
    assert row["population"] == 4 and row["episode_length"] == 7 and row["updates"] == 3
    assert row["rollouts_steps_per_s"] * row["rollouts_s"] == pytest.approx(4 * 7)
    assert row["optimize_steps_per_s"] * row["optimize_s"] == pytest.approx(4 * 7 * 3)
    assert row["extra_rollouts"] == pytest.approx(row["optimize_s"] / row["rollouts_s"] - 3)
    assert "simulator must be one of" in data["skipped"]["pendulum-nosuch"]


def test_scaling_runs_each_device_count_in_its_own_process(tmp_path):
    data = _bench(tmp_path, "bench_scaling", "--cpu", "--devices", "1,2", "--quick",
                  "--strategies", "PGPE", "--runs", "4", "--pairs", "4", "--dim", "6",
                  "--updates", "4", "--repeats", "1")
    rows = {(r["shard"], r["devices"]): r for r in data["rows"]}
    assert set(rows) == {("runs", 1), ("runs", 2), ("pairs", 1), ("pairs", 2)}
    assert all(r["median_s"] > 0 and r["same_as_1"] in ("equal", "close") for r in rows.values())
    assert rows[("runs", 1)]["efficiency"] == 1.0


def test_compare_versions_against_head(tmp_path):
    from experiments import paper

    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"],
                      capture_output=True).returncode != 0:
        pytest.skip("no git history")
    data = _bench(tmp_path, "compare_versions", "--base", "HEAD", "--quick", "--no-evosax",
                  "--strategies", "PGPE", "--updates", "8", "--runs", "2", "--dim", "10",
                  "--repeats", "2", process=True)  # imports the archived jpgpe
    _finite_ratio(data["ratios"]["PGPE: new / base"])
    assert {r["variant"] for r in data["rows"]} == {"PGPE new", f"PGPE base {data['config']['base_commit']}"}
    assert data["config"]["rates"] == dict(paper.FIG2_RATES)


def test_run_all_names_modules_that_exist():
    from benchmarks import run_all

    for name, module, _, _ in run_all.BENCHMARKS:
        assert (ROOT / "benchmarks" / f"{module}.py").exists(), name


def test_one_word_sampler_of_microbench_draws_the_mixture():
    """microbench sampler: the one-word draw (both cell look-ups) picks k with probability π
    and gives noise that is standard normal given k, so the timing compares correct draws."""
    w = jnp.array([[0.5, 1e-3], [0.3, 0.0], [0.2, 1 - 1e-3]])
    draws = 200_000
    got = [jax.jit(lambda key, f=f: microbench._one_word(key, w, (draws, 2), f))(jax.random.key(4))
           for f in (microbench._cells_by_gather, microbench._cells_by_sums)]
    for a, b in zip(*got):
        np.testing.assert_array_equal(a, b)
    k, z = map(np.asarray, got[0])
    for i in range(2):
        freq = np.bincount(k[:, i], minlength=3) / draws
        np.testing.assert_allclose(freq, w[:, i], atol=5 * np.sqrt(0.25 / draws))
        for j in np.flatnonzero(w[:, i]):
            zj = z[k[:, i] == j, i]
            se = 1 / np.sqrt(len(zj))
            assert abs(zj.mean()) < 5 * se and abs(zj.std() - 1) < 5 * se * 0.75, (i, j)


def test_the_counter_key_loop_keys_update_t_with_fold_in_t():
    """bench_step_variants' counter-key loop is the bare step with update t asked with
    ``fold_in(key, t)``: three updates equal three steps driven by hand."""
    from benchmarks import bench_step_variants as bsv
    from jpgpe.loop import steps

    s = common.strategy("PGPE", 4)
    state, key = s.init(jax.random.key(1)), jax.random.key(2)
    step = steps.ask_evaluate_tell(s, rastrigin)
    by_hand = state
    for t in range(3):
        by_hand = step(by_hand, jax.random.fold_in(key, t))[0]
    looped = jax.jit(bsv.counter_key_loop(s, rastrigin, 3))(state, key)
    for a, b in zip(jax.tree.leaves(looped), jax.tree.leaves(by_hand)):
        np.testing.assert_allclose(a, b, rtol=1e-6)


def test_step_variants_count_every_variant(tmp_path):
    data = _bench(tmp_path, "bench_step_variants", "--quick", "--strategies", "PGPE")
    variants = {(r["kind"], r["variant"]) for r in data["rows"]}
    assert {("keys", "split"), ("keys", "fold_in"), ("lowering", "jax_cpu_rule"),
            ("fitness", "sum_of_squares")} <= variants
    assert all(r["kernels_per_update"] > 0 and r["median_s"] > 0 for r in data["rows"])


def test_the_static_kernel_count_reads_loops_and_their_trip_counts():
    """kernels_per_update counts launches: a loop body times its known trip count, free
    instructions (parameters, tuples, bitcasts) not at all; a jitted scan of 1000 steps of
    one fusion each counts 1000 to 3000 (the body, its counter and copies)."""
    from benchmarks import kernels_per_update as kpu

    def loop(x):
        return jax.lax.scan(lambda c, _: (jnp.sin(c) * 2.0 + 1.0, None), x, None, length=1000)[0]

    hlo = jax.jit(loop).lower(jnp.ones(5)).compile().as_text()
    count = kpu.static_count(hlo)
    assert count["unknown_trip_loops"] == 0
    assert 1000 <= count["kernels"] <= 3000 + 10
    unknown = jax.jit(lambda x, n: jax.lax.while_loop(lambda c: c[1] < n, lambda c: (
        jnp.sin(c[0]), c[1] + 1), (x, 0))[0]).lower(jnp.ones(5), 3).compile().as_text()
    assert kpu.static_count(unknown)["unknown_trip_loops"] == 1


def test_an_instruction_with_a_nested_tuple_result_is_a_kernel():
    """A fusion that returns a tuple holding a tuple (e.g. an argmax's value and index
    beside another output) launches once, like any other."""
    from benchmarks import kernels_per_update as kpu

    hlo = "\n".join([
        "ENTRY %main (p: f32[4]) -> f32[] {",
        "  %p = f32[4]{0} parameter(0)",
        "  %f = ((f32[], s32[]), f32[4]{0}) fusion(f32[4]{0} %p), kind=kInput, calls=%c",
        "  %g = (f32[], s32[]) get-tuple-element(%f), index=0",
        "  ROOT %h = f32[] fusion(%g), kind=kLoop, calls=%d",
        "}"])
    assert kpu.static_count(hlo) == {"kernels": 2.0, "unknown_trip_loops": 0}


def test_the_trace_timeline_counts_the_device_idle_gaps():
    """kernels_per_update's timeline: the device span runs from the first kernel's start
    to the last one's end; idle time is what no kernel covers inside it (overlaps count
    once); host events are ranked by their total time."""
    from benchmarks import kernels_per_update as kpu

    dev = [dict(ph="X", pid=1, name="k", ts=t, dur=d) for t, d in
           ((0, 5), (3, 4), (20, 2), (22.5, 1))]  # covered 0-7, 20-22, 22.5-23.5
    host = [dict(ph="X", pid=2, name="a", ts=0, dur=3), dict(ph="X", pid=2, name="b", ts=0, dur=9),
            dict(ph="X", pid=2, name="a", ts=5, dur=8)]
    t = kpu.timeline(dev + host, {1})
    assert t["span_us"] == 23.5 and t["idle_us"] == 13.5
    assert (t["gaps_over_10us"], t["gaps_over_10us_total_us"]) == (1, 13.0)
    assert list(t["host"].items()) == [("a", [2, 11.0]), ("b", [1, 9.0])]
    assert dict(kpu.device_kernels(dev + host, {1})) == {"k": [4, 12.0]}


def test_the_gpu_evidence_command_runs_on_the_cpu(tmp_path):
    """``QUICK=1 bash benchmarks/gpu_session.sh evidence`` (CPU sizes, PGPE) brings back the 7
    files a remote GPU machine returns (at most 8), the JSON of every part in evidence.tgz; its
    user-loop part times optimize next to the bare loop on the same updates."""
    import os
    import tarfile

    out = tmp_path / "out"
    limits = {f"T_{part}": "400" for part in ("KERNELS", "LOOP", "SEG", "RL", "REPRO")}  # loaded CI
    # its checks read files and timings, no computed numbers: compiled at the fast level
    env = fast_compile({**os.environ, "QUICK": "1", "OUT": str(out), "JOBS": "1", **limits})
    proc = subprocess.run(["bash", "benchmarks/gpu_session.sh", "evidence"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    files = sorted(p.name for p in out.iterdir())
    assert files == ["evidence.tgz", "gpu.txt", "kernels.log", "reproduce.log", "rl.log",
                     "segments.log", "user_loop.log"]
    with tarfile.open(out / "evidence.tgz") as tar:
        names = set(tar.getnames())
        user_loop = _checked(json.load(tar.extractfile("json/user_loop.json")))
    for part in ("kernels_per_update", "user_loop", "segments", "rl", "reproduce"):
        assert f"json/{part}.json" in names, names
    loops = {r["loop"]: r for r in user_loop["rows"] if r["strategy"] == "PGPE"}
    assert {"optimize", "bare"} <= set(loops)  # and "base" where .gpu/ holds an old version
    assert all(r["median_s"] > 0 and r["updates"] == 20 for r in loops.values())
    _finite_ratio(user_loop["ratios"]["E=40 PGPE: optimize / bare"])
    assert any(n.startswith("hlo/") for n in names)
    assert "wrote" in (out / "user_loop.log").read_text()  # the benchmark ran to its end
