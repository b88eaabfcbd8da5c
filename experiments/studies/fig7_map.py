"""The Fig. 7 map: PGPE and SyS-MPGPE on 32 pre-registered pendulum variants.

The design, outcomes and analysis are fixed in docs/research/fig7_map.md; the design in code
is :mod:`experiments.studies.fig7_design` (32 variants, five algorithm cells each), run at
the paper's Fig. 7 step sizes, one pair per update. Every run of every algorithm and variant
advances in one compiled loop: per update each algorithm asks its pairs, all rollouts run in
one batched scan of the analytic twin with the variants' constants as traced values
(:mod:`jpgpe.tasks.pendulum.traced_constants`), and each algorithm tells its rewards.

Writes to --out: ``runs.npz`` (per run: final centre, its return and final angle, best
sample, curves, SyS-MPGPE mixtures), ``cells.csv`` and ``summary.json`` (per cell counts and
the pre-registered verdicts), ``map.png``, ``fig7.png`` and ``fig8.png`` (the PyBrain
variant), ``manifest.json``.

    python -m experiments.studies.fig7_map --variants pybrain --runs 10   # the CPU row
    python -m experiments.studies.fig7_map                                 # the whole map
    python -m experiments.studies.fig7_map --analyse results/fig7_map      # redo the report
    python -m experiments.studies.fig7_map --variants 0,2 --first-run 10 --runs 20  # runs 10-29
    python -m experiments.studies.fig7_map --merge DIR_0_9,DIR_10_29 --out DIR    # 30 runs;
        # with mjx_check.json in every folder, DIR/mjx_check.json sums them and lists the
        # verdicts that MJX labels would change
    python -m experiments.studies.fig7_map --quick
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments import paper
from experiments.lib import cli, records
from experiments.studies import fig7_map_report as report
from experiments.studies.fig7_design import (ALGORITHMS, META_FILE, MJX_CHECK_FILE, RUNS_FILE,
                                             select)

EXPERIMENT = "fig7_map"


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=30,
                        evaluations=100_000, log_points=100)
    p.add_argument("--variants", default="all",
                   help="'all', 'pybrain' (the PyBrain variant) or a comma list of indices")
    p.add_argument("--algorithms", default="all",
                   help="'all' or a comma list of pgpe, sys_mpgpe_k2, _k3, _k5, _k10 (the keys "
                        "stay those of the full design)")
    p.add_argument("--first-run", type=cli.nonnegative_int, default=0,
                   help="index of the first run of each cell: --first-run 10 --runs 20 runs "
                        "the registered runs 10-29 (their keys do not depend on --runs)")
    add_loop_options(p)
    p.add_argument("--analyse", type=Path, default=None,
                   help="only redo the report from this folder's runs.npz")
    p.add_argument("--combine", default=None,
                   help="only write one map (cells.csv, map.png, summary.json) to --out from "
                        "this comma list of result folders")
    p.add_argument("--merge", default=None,
                   help="only report, in --out, the runs of this comma list of result folders "
                        "together (e.g. runs 0-9 and 10-29 of the same variants)")
    p.add_argument("--fig8-grid", type=cli.nonnegative_int, default=256,
                   help="grid of the Fig. 8 slice (0: no slice)")
    return p


def add_loop_options(p) -> None:
    """``--step-unroll`` and ``--max-run-seconds`` of :mod:`fig7_map_run`'s compiled loop."""
    p.add_argument("--step-unroll", type=cli.positive_int, default=1,
                   help="time steps per iteration of the episode scan (speed only)")
    p.add_argument("--max-run-seconds", type=cli.positive_float, default=None,
                   help="stop (exit status 3) after a loop's first chunk if the loop would "
                        "take longer than this")


def strategy_of(name: str, k: int):
    """The algorithm at the paper's Fig. 7 step sizes, one pair per update."""
    extra = {} if name == "PGPE" else {"num_components": k}
    return paper.build(name, 3, paper.PENDULUM_INTERVAL, num_pairs=1,
                       **paper.rates_for(name, paper.FIG7_RATES), **extra)


def main(argv=None):
    args = cli.parse_args(build_parser(), argv,
                          quick=dict(runs=2, evaluations=400, log_points=4, fig8_grid=16))
    if args.combine is not None:
        return report.combine(args.combine.split(","), args.out)
    if args.merge is not None:
        folders = args.merge.split(",")
        summary = report.merge(folders, args.out)
        from experiments.studies import fig7_map_mjx

        check = fig7_map_mjx.merged_check(folders, summary["cells"])
        if check is not None:
            records.write_json(Path(args.out) / MJX_CHECK_FILE, check)
        records.write_manifest(args.out, records.metadata(args), figure="fig7",
                               experiment=EXPERIMENT)
        return summary
    if args.analyse is not None:
        return report.report(args.analyse, fig8_grid=args.fig8_grid)
    from experiments.studies import fig7_map_run as run

    variants = select(args.variants)
    if args.quick:  # short episodes, same code
        variants = [dict(v, num_steps=v["num_steps"] // 25) for v in variants]
    meta = records.metadata(args, variants=variants, algorithms=ALGORITHMS,
                            rates=dict(paper.FIG7_RATES))
    t0 = time.perf_counter()
    arrays, timing = run.run_map(variants, ALGORITHMS, strategy_of, args)
    meta["timing"] = {**timing, "total_s": time.perf_counter() - t0}
    np.savez_compressed(args.out / RUNS_FILE, **arrays)
    records.write_json(args.out / META_FILE, meta)
    summary = report.report(args.out, fig8_grid=args.fig8_grid)
    records.write_manifest(args.out, meta, figure="fig7", experiment=EXPERIMENT)
    return summary


if __name__ == "__main__":
    main()
