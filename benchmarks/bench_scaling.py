"""Scaling of ``optimize(shard=...)`` over the devices of one host (GPUs, or faked CPUs).

* ``runs``: the paper protocol with many runs (default 800 runs of 200-D Rastrigin, one
  pair per update), PGPE and SyS-MPGPE, on 1, 2, 4, ... devices (``--devices``):
  evaluations/s and the scaling efficiency, throughput on k devices / (k x one device).
  The final states must be bit-identical to one device's.
* ``pairs``: one run of each with many pairs per update (default 10^5); final states
  equal to one device's up to float rounding (``rtol`` 1e-4).

``same_as_1`` compares with the process of the fewest devices. On faked CPU devices XLA's
CPU compiler itself differs with the device count, so "close" is what to expect there
(tests/test_sharding.py checks bit-identity within one process).

Each device count runs in its own process (``CUDA_VISIBLE_DEVICES`` on GPUs; on a CPU
``--xla_force_host_platform_device_count``), timing ``jpgpe.optimize`` as a user calls it
(``progress=False``) after one warm-up call, median of ``--repeats``. On a CPU the faked
devices share the cores: the run checks the code, its efficiencies say nothing about GPUs.

    python -m benchmarks.bench_scaling                     # every GPU of the host
    python -m benchmarks.bench_scaling --cpu --devices 1,2,4 --quick
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tools import reporting

from benchmarks import common

NAMES = ("PGPE", "SysMPGPE")


def worker(args) -> None:
    """Time both layouts on this process's devices; final states to ``args.worker_out``."""
    import jax

    import jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    k, rows, states = len(jax.local_devices()), [], {}
    cases = [("runs", args.runs, 1), ("pairs", 1, args.pairs)]
    for name in args.strategies.split(","):
        for shard, runs, pairs in cases:
            s = common.strategy(name, args.dim, num_pairs=pairs)
            evals = max(s.population_size, args.updates * s.population_size)

            def call():
                res = jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=evals,
                                     num_runs=runs, shard=shard if k > 1 else None,
                                     progress=False, num_log_points=10)
                return jax.block_until_ready(res.final_state)

            final = call()
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                call()
                times.append(time.perf_counter() - t0)
            st = common.stats(times)
            rows.append({"strategy": name, "shard": shard, "devices": k, "runs": runs,
                         "pairs": pairs, **st, "evals_per_s": runs * evals / st["median_s"]})
            for i, leaf in enumerate(jax.tree.leaves(final)):
                states[f"{name}/{shard}/{i}"] = np.asarray(leaf)
    np.savez(args.worker_out, **states)
    print("RESULT " + json.dumps(rows))


def run_worker(k: int, args, out: Path) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(common.ROOT))
    if args.cpu:
        env.update(JAX_PLATFORMS="cpu",
                   XLA_FLAGS=f"--xla_force_host_platform_device_count={k}")
    else:
        env["CUDA_VISIBLE_DEVICES"] = ",".join(str(i) for i in range(k))
    cmd = [sys.executable, "-m", "benchmarks.bench_scaling", "--worker-out", str(out),
           "--runs", str(args.runs), "--pairs", str(args.pairs), "--dim", str(args.dim),
           "--updates", str(args.updates), "--repeats", str(args.repeats),
           "--strategies", args.strategies]
    proc = subprocess.run(cmd, env=env, cwd=common.ROOT, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"worker with {k} devices failed:\n{proc.stderr[-3000:]}")
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def compare(one: Path, other: Path) -> dict:
    """Per (strategy, shard): final states equal / close to the one-device run."""
    a, b = np.load(one), np.load(other)
    out = {}
    for key in a.files:
        case = key.rsplit("/", 1)[0]
        eq, close = out.get(case, (True, True))
        out[case] = (eq and np.array_equal(a[key], b[key], equal_nan=True),
                     close and np.allclose(a[key], b[key], rtol=1e-4, atol=1e-6, equal_nan=True))
    return {case: {"equal": e, "close": c} for case, (e, c) in out.items()}


def available_devices(cpu: bool) -> int:
    if cpu:
        return 8
    out = subprocess.run([sys.executable, "-c", "import jax; print(len(jax.local_devices()))"],
                         capture_output=True, text=True)
    return int(out.stdout.strip() or 1)


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--devices", default=None, help="comma list of device counts (default 1,2,4,..)")
    p.add_argument("--cpu", action="store_true", help="fake CPU devices instead of GPUs")
    p.add_argument("--runs", type=int, default=None, help="runs of the 'runs' layout (800)")
    p.add_argument("--pairs", type=int, default=None, help="pairs of the 'pairs' layout (1e5)")
    p.add_argument("--dim", type=int, default=200)
    p.add_argument("--updates", type=int, default=None, help="updates per call (100)")
    p.add_argument("--strategies", default=",".join(NAMES))
    p.add_argument("--worker-out", type=Path, default=None, help=argparse_hidden())
    args = p.parse_args(argv)
    args.runs = args.runs or (16 if args.quick else 800)
    args.pairs = args.pairs or (64 if args.quick else 100_000)
    args.updates = args.updates or (10 if args.quick else 100)
    args.repeats = args.repeats or (2 if args.quick else 5)
    if args.worker_out:
        return worker(args)
    most = available_devices(args.cpu)
    counts = [int(k) for k in args.devices.split(",")] if args.devices else \
        [2 ** i for i in range(most.bit_length()) if 2 ** i <= most]
    rows, checks = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in counts:
            rows += run_worker(k, args, Path(tmp) / f"{k}.npz")
            checks[k] = compare(Path(tmp) / f"{counts[0]}.npz", Path(tmp) / f"{k}.npz")
    base = {(r["strategy"], r["shard"]): r["evals_per_s"] for r in rows if r["devices"] == counts[0]}
    for r in rows:
        r["efficiency"] = r["evals_per_s"] / (base[(r["strategy"], r["shard"])] * r["devices"] / counts[0])
        check = checks[r["devices"]][f"{r['strategy']}/{r['shard']}"]
        r["same_as_1"] = "equal" if check["equal"] else ("close" if check["close"] else "DIFFERENT")
    reporting.print_table(rows, ["strategy", "shard", "devices", "runs", "pairs", "median_s",
                                 "evals_per_s", "efficiency", "same_as_1"], align="right")
    path = common.write_json("scaling", {"config": {k: getattr(args, k) for k in (
        "runs", "pairs", "dim", "updates", "repeats", "cpu", "quick")}, "devices": counts,
        "rows": rows}, args.out)
    print(f"wrote {path}")
    return rows


def argparse_hidden():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    main()
