"""Multi-device and multi-process runs.

* ``optimize(..., shard="runs")`` on 4 (faked) CPU devices gives exactly the results of
  the single-device run with the same key, and leaves the final state sharded over the 4
  devices along the run axis.
* ``optimize(..., shard="pairs")`` on the same 4 devices gives the single-device results up
  to float rounding (the sums over pairs become cross-device reductions), the fitness
  function sees the population split into 4 row blocks, ``tell`` gets the perturbations
  split the same way, and the final state is replicated on the 4 devices.
* Both layouts refuse sizes that do not divide over the devices, with a clear message.
* PGPE is checked with the pairs layout only: its state is SyS-MPGPE's (a mixture of one
  component), and the run axis is split the same way for every mixture strategy; the ES
  has a state of its own.
* ``python -m experiments.multihost`` as 2 processes on this machine (``jax.distributed`` with a
  localhost coordinator, gloo collectives, 2 faked devices each) gathers the same per-run
  results that one process gets by running the two blocks with the same keys.

Each case runs in a subprocess: the device count is fixed when JAX starts (the 4-device
cases in one).
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

# one worker runs the tests of the 4-device process's results (run once)
pytestmark = pytest.mark.xdist_group("sharding")


def _env(devices: int) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    env["JAX_PLATFORMS"] = "cpu"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


SHARDED_CHECK = textwrap.dedent("""
    import copy, json, sys
    import jax, numpy as np, jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    FIELDS = ["best_reward", "best_params", "best_so_far", "center_reward", "mean_reward",
              "num_nonfinite", "final_key"]

    def compare(single, other, tol):
        # close: |a - b| <= tol * (1 + |a|) elementwise (parameters are O(1), rewards O(100))
        close = lambda a, b: bool(np.allclose(np.asarray(a), np.asarray(b), rtol=tol, atol=tol,
                                              equal_nan=True))
        leaves_a = jax.tree.leaves(single.final_state)
        leaves_b = jax.tree.leaves(other.final_state)
        big = max(leaves_b, key=lambda x: x.size)
        return {
            "state_equal": all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
                               for a, b in zip(leaves_a, leaves_b)),
            "state_close": all(close(a, b) for a, b in zip(leaves_a, leaves_b)),
            "results_equal": {f: bool(np.array_equal(getattr(single, f), getattr(other, f),
                                                     equal_nan=True)) for f in FIELDS},
            "results_close": {f: close(getattr(single, f), getattr(other, f)) for f in FIELDS},
            "sharded_devices": len(big.sharding.device_set),
            "shard_rows": [int(sh.data.shape[0]) for sh in big.addressable_shards],
            "replicated": bool(big.sharding.is_fully_replicated),
            "spec": str(getattr(big.sharding, "spec", "")),
            "single_devices": len(leaves_a[0].sharding.device_set),
        }

    def spied(strategy, seen):
        # the same strategy, whose tell reports the sharding of the perturbations it gets
        class Spied(type(strategy)):
            def tell(self, state, ask_state, rewards):
                eps = ask_state.perturbations
                jax.debug.inspect_array_sharding(eps, callback=lambda sh: seen.append(
                    ["perturbations", list(eps.shape), list(sh.spec), len(sh.device_set)]))
                return super().tell(state, ask_state, rewards)
        out = copy.copy(strategy)
        object.__setattr__(out, "__class__", Spied)  # strategies are frozen dataclasses
        return out

    def spied_fitness(seen):
        def fitness(x):  # reports the sharding of each batch it is given
            jax.debug.inspect_array_sharding(x, callback=lambda sh: seen.append(
                ["fitness", list(x.shape), list(sh.spec), len(sh.device_set)]))
            return rastrigin(x)
        return fitness

    out = {"devices": len(jax.local_devices())}
    box = (-5.12, 5.12)
    # small: XLA:CPU's compile time grows with the batch (16 x 12 compiles 3x slower)
    strategies = {
        "SysMPGPE": jpgpe.SysMPGPE(4, box, num_components=4, num_pairs=4),
        "PGPE": jpgpe.PGPE(4, box, num_pairs=4),
        "ES": jpgpe.ES(4, box, num_parents=2, num_offspring=6),
    }
    for name, s in strategies.items():
        runs = 8 if name != "ES" else 4
        kw = dict(num_evaluations=12 * s.population_size, num_runs=runs, num_log_points=3,
                  progress=False)
        single = jpgpe.optimize(s, rastrigin, jax.random.key(3), **kw)
        if name != "PGPE":
            sharded = jpgpe.optimize(s, rastrigin, jax.random.key(3), shard="runs", **kw)
            out[name] = {"runs": runs, **compare(single, sharded, 1e-6)}
        if name == "ES":
            continue
        seen = []
        pairs = jpgpe.optimize(spied(s, seen), spied_fitness(seen), jax.random.key(3),
                               shard="pairs", **kw)
        out[name + "/pairs"] = {"runs": runs, "seen": seen, **compare(single, pairs, 1e-5)}

    # sizes that do not divide over the 4 devices: refused before anything is compiled
    cases = {
        "runs_indivisible": (jpgpe.PGPE(4), dict(num_runs=6, shard="runs")),
        "pairs_indivisible": (jpgpe.PGPE(4, num_pairs=6), dict(shard="pairs")),
        "pairs_half": (jpgpe.SysMPGPE(4, num_pairs=2), dict(shard="pairs")),  # 4 samples
        "population_indivisible": (jpgpe.ES(4, num_parents=2, num_offspring=6),
                                   dict(shard="pairs")),
        "baseline_indivisible": (jpgpe.MPGPE(4, num_samples=6), dict(shard="pairs")),
    }
    out["refused"] = {}
    for name, (strategy, kw) in cases.items():
        try:
            jpgpe.optimize(strategy, rastrigin, jax.random.key(0), num_evaluations=12,
                           progress=False, **kw)
        except ValueError as e:
            out["refused"][name] = str(e)
        else:
            out["refused"][name] = None
    print("RESULT " + json.dumps(out))
""")


def _run(code: str, devices: int, timeout: float = 300):
    proc = subprocess.run([sys.executable, "-c", code], env=_env(devices), cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.fixture(scope="module")
def sharded_run():
    return _run(SHARDED_CHECK, devices=4)


def test_four_fake_devices(sharded_run):
    assert sharded_run["devices"] == 4


@pytest.mark.parametrize("name", ["SysMPGPE", "ES"])
def test_sharded_equals_single_device(sharded_run, name):
    r = sharded_run[name]
    assert r["state_close"], r
    assert r["state_equal"], r  # the same program on each shard: bit-identical
    # every sample value and the states are bit-identical; the one-row center evaluation
    # may compile differently for the per-device batch of runs (last-bit differences)
    exact = {f: ok for f, ok in r["results_equal"].items() if f != "center_reward"}
    assert all(exact.values()), r["results_equal"]
    assert r["results_close"]["center_reward"], r


@pytest.mark.parametrize("name", ["SysMPGPE", "ES"])
def test_final_state_is_sharded_over_runs(sharded_run, name):
    r = sharded_run[name]
    assert r["sharded_devices"] == 4, r
    assert r["shard_rows"] == [r["runs"] // 4] * 4, r  # the run axis is split evenly
    assert "runs" in r["spec"], r
    assert r["single_devices"] == 1


@pytest.mark.parametrize("name", ["SysMPGPE", "PGPE"])
def test_pairs_sharded_close_to_single_device(sharded_run, name):
    r = sharded_run[name + "/pairs"]
    assert r["state_close"], r  # 1e-5 (float32): only the order of the sums differs
    assert all(r["results_close"].values()), r["results_close"]
    for field in ("num_nonfinite", "final_key"):  # integers: exactly equal
        assert r["results_equal"][field], r["results_equal"]


@pytest.mark.parametrize("name", ["SysMPGPE", "PGPE"])
def test_pairs_split_over_devices(sharded_run, name):
    r = sharded_run[name + "/pairs"]
    seen = {(what, tuple(shape)): (tuple(spec), devices) for what, shape, spec, devices in r["seen"]}
    # one run's batch of 2 x 4 pairs: rows split over the 4 devices, the run axis (added by
    # vmap) not split
    assert seen[("fitness", (8, 4))] == ((None, "pairs"), 4), seen
    assert seen[("perturbations", (4, 4))] == ((None, "pairs"), 4), seen
    assert seen[("fitness", (1, 4))] == ((), 4), seen  # the center's value: on every device
    # the state stays whole on every device
    assert r["replicated"] and r["sharded_devices"] == 4, r
    assert r["shard_rows"] == [r["runs"]] * 4, r


def test_refuses_sizes_that_do_not_divide(sharded_run):
    r = sharded_run["refused"]
    for name, error in r.items():
        assert error and "divisible by the 4 local devices" in error, (name, error)
    assert "num_runs" in r["runs_indivisible"] and "got 6" in r["runs_indivisible"]
    assert "pairs axis" in r["pairs_indivisible"] and "got 6" in r["pairs_indivisible"]
    assert "pairs axis" in r["pairs_half"] and "got 2" in r["pairs_half"]
    assert "population" in r["population_indivisible"] and "got 6" in r["population_indivisible"]
    assert "population" in r["baseline_indivisible"]


@pytest.mark.parametrize("kw, needle", [
    (dict(shard="devices"), "shard must be None, 'runs' or 'pairs'"),
    (dict(shard="none"), "shard must be None"),
])
def test_bad_shard_argument(kw, needle):
    import jax

    import jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    with pytest.raises(ValueError, match=needle):
        jpgpe.optimize(jpgpe.PGPE(4), rastrigin, jax.random.key(0), num_evaluations=8,
                       progress=False, **kw)


def test_pairs_on_one_device_is_the_plain_run():
    import jax

    import jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    if len(jax.local_devices()) != 1:
        pytest.skip("needs one local device")
    s = jpgpe.PGPE(4, num_pairs=3)
    kw = dict(num_evaluations=5 * s.population_size, num_runs=2, num_log_points=1, progress=False)
    a = jpgpe.optimize(s, rastrigin, jax.random.key(1), **kw)
    b = jpgpe.optimize(s, rastrigin, jax.random.key(1), shard="pairs", **kw)
    np.testing.assert_array_equal(b.best_so_far, a.best_so_far)
    for x, y in zip(jax.tree.leaves(a.final_state), jax.tree.leaves(b.final_state)):
        np.testing.assert_array_equal(np.asarray(y), np.asarray(x))


@pytest.mark.parametrize("argv, layout", [([], None), (["--shard", "none"], None),
                                           (["--shard", "runs"], "runs"),
                                           (["--shard", "pairs"], "pairs")])
def test_experiment_scripts_shard_option(tmp_path, monkeypatch, argv, layout):
    import jpgpe
    from experiments.lib import cli, runs

    parser = cli.make_parser("t", module="t", runs=2, evaluations=8)
    args = cli.parse_args(parser, ["--out", str(tmp_path), *argv])
    assert cli.shard_layout(args) == layout
    seen = {}

    def fake_optimize(*a, **kw):  # what run_and_save passes on
        seen.update(kw)
        raise RuntimeError("stop")

    monkeypatch.setattr(jpgpe, "optimize", fake_optimize)
    with pytest.raises(RuntimeError, match="stop"):
        runs.run_and_save(args, "x", jpgpe.PGPE(2), lambda x: x.sum(-1), key=0, meta={})
    assert seen["shard"] == layout


def test_sweep_passes_shard_on(tmp_path, monkeypatch):
    import jpgpe
    from experiments import sweep

    seen = {}

    def fake_optimize(*a, **kw):
        seen.update(kw)
        raise RuntimeError("stop")

    monkeypatch.setattr(jpgpe, "optimize", fake_optimize)
    with pytest.raises(RuntimeError, match="stop"):
        sweep.main(["--algorithms", "PGPE", "--dims", "4", "--seeds", "0", "--runs", "2",
                    "--evaluations", "40", "--shard", "runs", "--no-progress",
                    "--out", str(tmp_path / "sw")])
    assert seen["shard"] == "runs"


def test_experiment_scripts_refuse_unknown_shard(tmp_path, capsys):
    from experiments.lib import cli

    parser = cli.make_parser("t", module="t", runs=2, evaluations=8)
    with pytest.raises(SystemExit):
        cli.parse_args(parser, ["--out", str(tmp_path), "--shard", "devices"])
    assert "invalid choice" in capsys.readouterr().err


def test_multihost_shard_option():
    from experiments import multihost

    assert multihost.parse_args([]).shard == "runs"
    assert multihost.parse_args(["--no-shard"]).shard == "none"
    assert multihost.parse_args(["--shard", "pairs"]).shard == "pairs"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


MULTIHOST_ARGS = ["--strategy", "SysMPGPE", "--dim", "10", "--runs", "8", "--evaluations", "120",
                  "--log-points", "3", "--seed", "5", "--lr-mu-grid", "0.05,0.1,0.2,0.4"]


def test_multihost_two_processes(tmp_path):
    port = _free_port()
    out = tmp_path / "mh"
    procs = []
    for pid in (0, 1):
        cmd = [sys.executable, "-m", "experiments.multihost", "--coordinator", f"localhost:{port}",
               "--num-processes", "2", "--process-id", str(pid), "--out", str(out),
               *MULTIHOST_ARGS]
        procs.append(subprocess.Popen(cmd, env=_env(2), cwd=ROOT, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True))
    logs = []
    try:
        for p in procs:
            logs.append(p.communicate(timeout=240)[0])
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log[-3000:]
    data = np.load(out / "multihost.npz")
    summary = json.loads((out / "multihost.json").read_text())
    assert summary["processes"] == 2 and len(summary["devices"]) == 4
    assert data["best_reward"].shape == (8,)
    assert data["best_params"].shape == (8, 10)
    assert data["process_of_run"].tolist() == [0] * 4 + [1] * 4
    np.testing.assert_allclose(data["lr_mu"], [0.05, 0.1, 0.2, 0.4] * 2)

    # the reference: one process, the two blocks one after the other with the same keys
    code = textwrap.dedent(f"""
        import json, sys
        sys.argv = ["multihost"] + {MULTIHOST_ARGS!r}
        import numpy as np
        from experiments import multihost
        args = multihost.parse_args(sys.argv[1:])
        args.num_processes = 2
        s = multihost.make_strategy(args)
        best, params, curves = [], [], []
        for p in (0, 1):
            res = multihost.run_block(args, s, p)[0]
            best += np.asarray(res.best_reward, np.float64).tolist()
            params += np.asarray(res.best_params, np.float64).tolist()
            curves += np.asarray(res.best_so_far, np.float64).tolist()
        print("RESULT " + json.dumps({{"best": best, "params": params, "curves": curves}}))
    """)
    ref = _run(code, devices=2, timeout=240)
    np.testing.assert_allclose(data["best_reward"], ref["best"], rtol=1e-6)
    np.testing.assert_allclose(data["best_params"], ref["params"], rtol=1e-6)
    np.testing.assert_allclose(data["best_so_far"], ref["curves"], rtol=1e-6)
