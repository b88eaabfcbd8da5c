"""Independent runs spread over several processes (hosts) with ``jax.distributed``.

Every process starts this same script with its own process id. They meet at a coordinator
(process 0's host and a free port), split the runs into equal contiguous blocks (process p
does runs p·R/N ... (p+1)·R/N − 1) and each runs ``jpgpe.optimize`` on its block, spread
over its own local devices with ``shard="runs"`` (``--shard pairs`` splits every update's
samples over them instead, ``--shard none`` uses one). Then the per-run results are gathered
to every process with ``multihost_utils.process_allgather`` and process 0 writes them.

A meta-parameter sweep splits the same way: ``--lr-mu-grid 0.05,0.1,0.2,0.4`` gives run r
the value ``grid[r % len(grid)]``, so the grid × seeds table is spread over the processes.

Keys: process p uses ``fold_in(key(--seed), p)`` for its block, so a result depends on the
number of processes; it equals what one process gets by running the blocks one after
another with those keys (tests/test_sharding.py checks this).

On one machine, two processes (CPU; each may also fake several local devices):

    python -m experiments.multihost --coordinator localhost:12355 --num-processes 2 --process-id 0 &
    python -m experiments.multihost --coordinator localhost:12355 --num-processes 2 --process-id 1

On a cluster, run one process per host with the coordinator at process 0's address; the
three settings can also come from the environment (``JPGPE_COORDINATOR``,
``JPGPE_NUM_PROCESSES``, ``JPGPE_PROCESS_ID``), or be left out where ``jax.distributed``
detects them itself (SLURM, Open MPI, Cloud TPU). With ``--num-processes 1`` (the default)
the script runs alone without ``jax.distributed``.

Output (process 0): ``<out>/multihost.npz`` (best_reward (R,), best_params (R, n),
best_so_far / center_reward / mean_reward (R, L), evaluations (L,), process_of_run (R,),
lr_mu (R,)) and ``<out>/multihost.json`` (settings, per-process timings, a summary).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from jpgpe import presets

from experiments import paper
from experiments.lib.cli import SHARD_CHOICES
from experiments.lib.records import RESULTS_ROOT

STRATEGIES = tuple(presets.ALGORITHMS)
#: the ES population of --strategy ES
ES_POPULATION = (15, 100)


def parse_args(argv=None):
    env = os.environ.get
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--coordinator", default=env("JPGPE_COORDINATOR"),
                   help="host:port of process 0 (env JPGPE_COORDINATOR)")
    p.add_argument("--num-processes", type=int, default=env("JPGPE_NUM_PROCESSES"),
                   help="number of processes (env JPGPE_NUM_PROCESSES; default 1)")
    p.add_argument("--process-id", type=int, default=env("JPGPE_PROCESS_ID"),
                   help="this process's index, 0 .. N-1 (env JPGPE_PROCESS_ID)")
    p.add_argument("--auto", action="store_true",
                   help="let jax.distributed.initialize() detect the cluster (SLURM, MPI, TPU)")
    p.add_argument("--strategy", type=presets.algorithm_name, choices=STRATEGIES,
                   default="SysMPGPE",
                   help=f"one of {', '.join(STRATEGIES)} (any spelling); Fig. 2's step sizes")
    p.add_argument("--dim", type=int, default=200, help="Rastrigin dimensions (200)")
    p.add_argument("--runs", type=int, default=8, help="runs in all, over all processes (8)")
    p.add_argument("--evaluations", type=int, default=20_000, help="evaluations per run")
    p.add_argument("--pairs", type=int, default=1, help="symmetric pairs per update (PGPE family)")
    p.add_argument("--lr-mu-grid", default=None,
                   help="comma list of α_μ values, cycled over the runs (a sweep over processes)")
    p.add_argument("--log-points", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--minimize", action="store_true", help="minimise Rastrigin (default: maximise)")
    p.add_argument("--shard", choices=SHARD_CHOICES, default="runs",
                   help="layout over each process's local devices (jpgpe.optimize's shard): "
                        "'runs' (default; one device when the block does not divide evenly), "
                        "'pairs' (every update's samples split over the devices) or 'none'")
    p.add_argument("--no-shard", dest="shard", action="store_const", const="none",
                   help="the same as --shard none")
    p.add_argument("--out", type=Path, default=RESULTS_ROOT / "multihost")
    args = p.parse_args(argv)
    args.num_processes = int(args.num_processes or 1)
    args.process_id = int(args.process_id or 0)
    if args.num_processes > 1 and not args.auto and not args.coordinator:
        p.error("--coordinator host:port is needed with --num-processes > 1 (or --auto)")
    if not 0 <= args.process_id < args.num_processes:
        p.error(f"--process-id must be in [0, {args.num_processes}), got {args.process_id}")
    return args


def init_distributed(args) -> None:
    """Join the other processes (before any JAX computation)."""
    import jax

    if args.num_processes == 1 and not args.auto:
        return
    # CPU processes exchange data through gloo (GPUs use NCCL by themselves; harmless there)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if args.auto:
        jax.distributed.initialize()
    else:
        jax.distributed.initialize(coordinator_address=args.coordinator,
                                   num_processes=args.num_processes, process_id=args.process_id)


def make_strategy(args):
    """``--strategy`` at Fig. 2's step sizes, n = ``--dim`` (``--pairs`` for PGPE and
    SyS-MPGPE; MPGPE takes one sample per update, the ES its population (15, 100))."""
    fig = paper.FIGURES["fig2"]
    if args.strategy == "ES":
        mu, lam = ES_POPULATION
        return fig.strategy("ES", num_params=args.dim, num_parents=mu, num_offspring=lam)
    pairs = 1 if args.strategy == "MPGPE" else args.pairs
    return fig.strategy(args.strategy, num_params=args.dim, num_pairs=pairs)


def block_of(process: int, num_processes: int, runs: int) -> range:
    """The runs process ``process`` does: an equal contiguous block."""
    if runs % num_processes:
        raise ValueError(f"--runs ({runs}) must be divisible by the number of processes "
                         f"({num_processes})")
    per = runs // num_processes
    return range(process * per, (process + 1) * per)


def run_block(args, strategy, process: int):
    """``jpgpe.optimize`` on this process's block of runs.

    Returns ``(result, lr_mu, seconds, shard)``, ``shard`` the layout used (None: one device).
    """
    import jax
    import numpy as np

    import jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    runs = block_of(process, args.num_processes, args.runs)
    hp = strategy.default_hyperparams()
    lr_mu = None
    if args.lr_mu_grid:
        if not hasattr(hp, "lr_mu"):
            raise SystemExit(f"--lr-mu-grid needs a PGPE-family strategy, not {args.strategy}")
        grid = np.asarray([float(x) for x in args.lr_mu_grid.split(",")])
        lr_mu = grid[np.asarray(runs) % grid.size]
        hp = hp._replace(lr_mu=lr_mu)
    elif hasattr(hp, "lr_mu"):
        lr_mu = np.full(len(runs), float(hp.lr_mu))
    shard = None if args.shard == "none" else args.shard
    if shard == "runs" and len(runs) % jax.local_device_count():
        shard = None
    key = jax.random.fold_in(jax.random.key(args.seed), process)
    t0 = time.perf_counter()
    res = jpgpe.optimize(strategy, rastrigin, key, num_evaluations=args.evaluations,
                         num_runs=len(runs), maximize=not args.minimize, hyperparams=hp,
                         num_log_points=args.log_points, progress=False, shard=shard)
    return res, lr_mu, time.perf_counter() - t0, shard


def main(argv=None):
    args = parse_args(argv)
    init_distributed(args)

    import jax
    import numpy as np

    from jpgpe.tasks import rastrigin as ras

    strategy = make_strategy(args)
    me = jax.process_index() if args.num_processes > 1 or args.auto else 0
    count = jax.process_count() if args.num_processes > 1 or args.auto else 1
    args.num_processes = count
    res, lr_mu, seconds, sharded = run_block(args, strategy, me)
    print(f"[process {me}/{count}] runs {list(block_of(me, count, args.runs))} on "
          f"{jax.local_device_count()} local device(s) (sharded: {sharded}): {seconds:.2f} s, "
          f"best {np.max(res.best_reward) if not args.minimize else np.min(res.best_reward):.6g}",
          flush=True)

    local = {
        "best_reward": np.asarray(res.best_reward, np.float64),
        "best_params": np.asarray(res.best_params, np.float64),
        "best_so_far": np.asarray(res.best_so_far, np.float64),
        "center_reward": np.asarray(res.center_reward, np.float64),
        "mean_reward": np.asarray(res.mean_reward, np.float64),
        "lr_mu": np.asarray(lr_mu if lr_mu is not None else np.full(len(res.best_reward), np.nan)),
        "process_of_run": np.full(len(res.best_reward), me, np.int32),
        "seconds": np.asarray([seconds]),
    }
    if count > 1:
        from jax.experimental import multihost_utils

        # (N, block, ...) on every process, then the blocks in process order
        gathered = {k: np.asarray(multihost_utils.process_allgather(v)) for k, v in local.items()}
        merged = {k: v.reshape((-1,) + v.shape[2:]) for k, v in gathered.items()}
    else:
        merged = local
    if me == 0:
        args.out.mkdir(parents=True, exist_ok=True)
        seconds_all = merged.pop("seconds").tolist()
        np.savez(args.out / "multihost.npz", evaluations=np.asarray(res.evaluations), **merged)
        n = args.dim
        quality = ras.fraction_of_optimum(merged["best_reward"], n, maximize=not args.minimize)
        summary = {
            "settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "strategy": repr(strategy),
            "processes": count,
            "devices": [str(d) for d in jax.devices()],
            "seconds_per_process": seconds_all,
            "runs": args.runs,
            "best_reward": merged["best_reward"].tolist(),
            "quality_of_best": {"mean": float(np.mean(quality)), "min": float(np.min(quality)),
                                "max": float(np.max(quality))},
        }
        (args.out / "multihost.json").write_text(json.dumps(summary, indent=1) + "\n")
        print(f"wrote {args.out / 'multihost.npz'} and multihost.json: {args.runs} runs from "
              f"{count} process(es), best-sample quality {summary['quality_of_best']}", flush=True)
    if count > 1:
        jax.distributed.shutdown()


if __name__ == "__main__":
    main()
