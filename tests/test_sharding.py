"""Multi-device and multi-process runs.

* ``optimize(..., shard_runs=True)`` on 4 (faked) CPU devices gives exactly the results of
  the single-device run with the same key, and leaves the final state sharded over the 4
  devices along the run axis.
* ``experiments/multihost.py`` as 2 processes on this machine (``jax.distributed`` with a
  localhost coordinator, gloo collectives, 2 faked devices each) gathers the same per-run
  results that one process gets by running the two blocks with the same keys.

Each case runs in a subprocess: the device count is fixed when JAX starts.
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


def _env(devices: int) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    env["JAX_PLATFORMS"] = "cpu"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


SHARDED_CHECK = textwrap.dedent("""
    import json, sys
    import jax, numpy as np, jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    out = {"devices": len(jax.local_devices())}
    box = (-5.12, 5.12)
    strategies = {
        "SysMPGPE": jpgpe.SysMPGPE(12, box, num_components=4),
        "PGPE": jpgpe.PGPE(12, box, num_pairs=2),
        "ES": jpgpe.ES(12, box, num_parents=2, num_offspring=6),
    }
    for name, s in strategies.items():
        runs = 8 if name != "ES" else 4
        kw = dict(num_evaluations=24 * s.population_size, num_runs=runs, num_log_points=3,
                  progress=False)
        single = jpgpe.optimize(s, rastrigin, jax.random.key(3), **kw)
        sharded = jpgpe.optimize(s, rastrigin, jax.random.key(3), shard_runs=True, **kw)
        leaves_a = jax.tree.leaves(single.final_state)
        leaves_b = jax.tree.leaves(sharded.final_state)
        same = [bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)) for a, b in zip(leaves_a, leaves_b)]
        close = [bool(np.allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=0, equal_nan=True))
                 for a, b in zip(leaves_a, leaves_b)]
        fields = ["best_reward", "best_params", "best_so_far", "center_reward", "mean_reward",
                  "num_nonfinite", "final_key"]
        results_equal = {f: bool(np.array_equal(getattr(single, f), getattr(sharded, f),
                                                equal_nan=True)) for f in fields}
        big = max(leaves_b, key=lambda x: x.size)
        out[name] = {
            "state_equal": all(same), "state_close": all(close), "results_equal": results_equal,
            "sharded_devices": len(big.sharding.device_set),
            "shard_rows": [int(sh.data.shape[0]) for sh in big.addressable_shards],
            "runs": runs,
            "spec": str(getattr(big.sharding, "spec", "")),
            "single_devices": len(leaves_a[0].sharding.device_set),
        }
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


@pytest.mark.parametrize("name", ["SysMPGPE", "PGPE", "ES"])
def test_sharded_equals_single_device(sharded_run, name):
    r = sharded_run[name]
    assert r["state_close"], r
    assert r["state_equal"], r  # the same program on each shard: bit-identical
    assert all(r["results_equal"].values()), r["results_equal"]


@pytest.mark.parametrize("name", ["SysMPGPE", "PGPE", "ES"])
def test_final_state_is_sharded_over_runs(sharded_run, name):
    r = sharded_run[name]
    assert r["sharded_devices"] == 4, r
    assert r["shard_rows"] == [r["runs"] // 4] * 4, r  # the run axis is split evenly
    assert "runs" in r["spec"], r
    assert r["single_devices"] == 1


def test_shard_runs_needs_divisible_runs():
    code = textwrap.dedent("""
        import jax, jpgpe
        from jpgpe.tasks.rastrigin import rastrigin
        try:
            jpgpe.optimize(jpgpe.PGPE(4), rastrigin, jax.random.key(0), num_evaluations=8,
                           num_runs=6, shard_runs=True, progress=False)
        except ValueError as e:
            print("RESULT " + __import__("json").dumps({"error": str(e)}))
        else:
            print('RESULT {"error": null}')
    """)
    r = _run(code, devices=4, timeout=120)
    assert r["error"] and "divisible" in r["error"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


MULTIHOST_ARGS = ["--strategy", "SysMPGPE", "--dim", "10", "--runs", "8", "--evaluations", "120",
                  "--log-points", "3", "--seed", "5", "--lr-mu-grid", "0.05,0.1,0.2,0.4"]


def test_multihost_two_processes(tmp_path):
    port = _free_port()
    out = tmp_path / "mh"
    script = str(ROOT / "experiments" / "multihost.py")
    procs = []
    for pid in (0, 1):
        cmd = [sys.executable, script, "--coordinator", f"localhost:{port}", "--num-processes", "2",
               "--process-id", str(pid), "--out", str(out), *MULTIHOST_ARGS]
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
        sys.argv = ["multihost.py"] + {MULTIHOST_ARGS!r}
        sys.path.insert(0, {str(ROOT / 'experiments')!r})
        import numpy as np
        import multihost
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
