"""Pendulum rollout throughput: MJX vs the analytic JAX twin, at a few batch sizes.

Histories/s = rollouts (episodes) per second; steps/s = histories/s x steps per episode.
Compile time (lower + compile) is measured separately from the steady-state run time, which
is the median of ``--reps`` timed calls (each blocked until ready).

    python benchmarks/bench_pendulum.py                 # full table, writes results/pendulum_bench/
    python benchmarks/bench_pendulum.py --quick         # seconds
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from experiments import common  # noqa: E402


def bench_one(simulator, batch, steps, reps, dtype, seed):
    import jax
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import Pendulum

    task = Pendulum(simulator=simulator, num_steps=steps, dtype=dtype)
    w = jnp.asarray(np.random.default_rng(seed).uniform(-20, 20, (batch, 3)), dtype)
    t0 = time.perf_counter()
    compiled = task._rollout_jit.lower(w).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(w))  # warm-up
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(w))
        times.append(time.perf_counter() - t0)
    med = float(np.median(times))
    return {"simulator": simulator, "batch": batch, "steps": steps,
            "dtype": jnp.dtype(dtype).name, "compile_s": round(compile_s, 3),
            "run_s_median": med, "run_s_all": [round(t, 5) for t in times],
            "histories_per_s": batch / med, "steps_per_s": batch * steps / med}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiny sizes (seconds)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default results/pendulum_bench/)")
    p.add_argument("--steps", type=int, default=None, help="steps per episode (2000)")
    p.add_argument("--reps", type=int, default=None, help="timed repetitions (5)")
    p.add_argument("--mjx-batches", default=None, help="comma list (1,64,1024,4096)")
    p.add_argument("--analytic-batches", default=None, help="comma list (1,64,1024,4096,16384)")
    p.add_argument("--float64", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    quick = args.quick
    steps = args.steps or (100 if quick else 2000)
    reps = args.reps or (2 if quick else 5)
    mjx_b = [int(b) for b in (args.mjx_batches or ("1,64" if quick else "1,64,1024,4096")).split(",")]
    an_b = [int(b) for b in (args.analytic_batches or
                             ("1,64" if quick else "1,64,1024,4096,16384")).split(",")]
    out = args.out or ROOT / "results" / ("_scratch/pendulum_bench" if quick else "pendulum_bench")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    args.experiment = "bench_pendulum"
    args.argv = list(sys.argv[1:] if argv is None else argv)

    import jax
    import jax.numpy as jnp
    import mujoco

    if args.float64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if args.float64 else jnp.float32
    rows = []
    for sim, batches in (("analytic", an_b), ("mjx", mjx_b)):
        for b in batches:
            if not args.no_progress:
                print(f"[bench_pendulum] {sim} batch={b} steps={steps}", flush=True)
            rows.append(bench_one(sim, b, steps, reps, dtype, args.seed))
    table = [{k: r[k] for k in ("simulator", "batch", "steps", "compile_s", "run_s_median",
                                 "histories_per_s", "steps_per_s")} for r in rows]
    common.print_table(table, title="pendulum rollout throughput (median of reps)")
    import os

    # the machine may be shared: record how busy it was (1-, 5-, 15-minute load averages)
    meta = common.metadata(args, mujoco=mujoco.__version__, dtype=jnp.dtype(dtype).name,
                           load_average=list(os.getloadavg()))
    meta["command"] = "python benchmarks/bench_pendulum.py" + (
        " " + " ".join(args.argv) if args.argv else "")
    common.write_json(out / "bench.json", {"rows": rows, "meta": meta})
    return {"rows": rows, "out": str(out)}


if __name__ == "__main__":
    main()
