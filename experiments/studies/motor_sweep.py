"""The motor sweep: the Fig. 7 map's PyBrain variant at five torques across its 3-reversal band.

Registered in docs/research/motor_sweep.md. The torques are evenly spaced over the band of
:func:`experiments.paper.reversal_band` (its ends rounded inwards to 1 mN m); at each, the
map's five algorithm cells (PGPE, SyS-MPGPE K = 2, 3, 5, 10: the map's ``strategy_of`` at the
paper's Fig. 7 step sizes) run 30 runs of 10⁵ evaluations in the map's compiled loop
(:func:`experiments.studies.fig7_map_run.run_groups`) and are judged by the map's outcomes
and verdicts (:mod:`experiments.studies.motor_sweep_report`). Torque t is design index 32 + t,
so its cells' keys continue the map's.

A finished cell is written to ``--out/cells/u<torque>_<algorithm>.npz`` as soon as its loop
ends; a call skips the cells already there (resume), runs the others ``--loop-cells`` at a
time (default 5, a torque's cells in one loop as the map runs a variant's: on the 2-core CPU
1.8 times faster than a loop per cell; 25: the whole sweep in one loop, for a GPU) and ends
with the report of every cell present: ``summary.json``, ``torques.csv``,
``balancing_vs_torque.png``, ``manifest.json``.

    python -m experiments.studies.motor_sweep --no-progress          # the sweep, resumable
    python -m experiments.studies.motor_sweep --torques 0 --no-progress     # a chunk (a torque)
    python -m experiments.studies.motor_sweep --loop-cells 25 --step-unroll 32  # one GPU
    python -m experiments.studies.motor_sweep --quick
"""
from __future__ import annotations

import functools
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from experiments import paper
from experiments.lib import cli, records
from experiments.studies import fig7_map_run, motor_sweep_report as report
from experiments.studies.fig7_design import ALGORITHMS, GROUPS
from experiments.studies.fig7_map import add_loop_options, strategy_of

EXPERIMENT = "motor_sweep"
#: torques across the band, and the design index of the first (after the map's variants)
NUM_TORQUES = 5
FIRST_INDEX = len(paper.fig7_variants())
CELLS_DIR = "cells"
#: a cell file's per-run arrays (besides its ``protocol`` and ``meta`` JSON strings)
CELL_ARRAYS = ("run_index", "centre", "centre_return", "centre_final_qpos", "best_return",
               "best_params", "final_mean_sample_return")


def base_variant() -> dict:
    """The map's PyBrain variant, which every torque of the sweep keeps but its motor."""
    return paper.pendulum_variant("pybrain")


@functools.lru_cache(maxsize=None)
def band() -> tuple[float, float]:
    """The PyBrain variant's 3-reversal band of motor torques (N m), the map's computation."""
    v = base_variant()
    return paper.reversal_band(v["pole"], v["friction"])


def torques(n: int = NUM_TORQUES) -> list[float]:
    """``n`` torques evenly spaced from the band's lower end rounded up to 1 mN m to its
    upper end rounded down to 1 mN m (registration §2)."""
    lo, hi = band()
    ends = math.ceil(lo * 1000) / 1000, math.floor(hi * 1000) / 1000
    return [round(float(u), 7) for u in np.linspace(*ends, n)]


def design(quick: bool = False) -> list[dict]:
    """The sweep's variants: the PyBrain variant at each torque, design index 32 + t
    (``quick``: episodes 25 times shorter, as the map's --quick)."""
    base = base_variant()
    out = []
    for t, u in enumerate(torques()):
        v = dict(base, index=FIRST_INDEX + t, torque_index=t, u_max=u,
                 name=f"{base['name']}/u{u:.4f}")
        out.append(dict(v, num_steps=v["num_steps"] // 25) if quick else v)
    return out


def cell_path(out: Path, v: dict, slug: str) -> Path:
    return Path(out) / CELLS_DIR / f"u{v['u_max']:.4f}_{slug}.npz"


def protocol(args, v: dict) -> dict:
    """What a cell's runs depend on; a finished cell is reused only if its own is equal."""
    return {"u_max": v["u_max"], "index": v["index"], "num_steps": v["num_steps"],
            "runs": args.runs, "evaluations": args.evaluations, "log_points": args.log_points,
            "seed": args.seed}


def read_cell(path: Path) -> tuple[dict, dict, dict]:
    """A cell file's per-run arrays, protocol and meta."""
    with np.load(path) as f:
        arrays = {k: f[k] for k in CELL_ARRAYS}
        return arrays, json.loads(str(f["protocol"])), json.loads(str(f["meta"]))


def pending(args, variants, slugs) -> list[tuple[dict, str]]:
    """The selected cells without a finished file; a file of another protocol is an error."""
    todo = []
    for v in variants:
        for slug in slugs:
            path = cell_path(args.out, v, slug)
            if not path.exists():
                todo.append((v, slug))
            elif read_cell(path)[1] != protocol(args, v):
                raise SystemExit(f"{path} holds runs of another protocol than this call's "
                                 f"({read_cell(path)[1]} != {protocol(args, v)}): use another --out")
    return todo


def run_loop(cells, args) -> tuple[dict, dict]:
    """Run ``cells`` [(variant, algorithm slug)] in one compiled loop of the map's; returns
    per cell its arrays (:data:`CELL_ARRAYS`), and the loop's timing."""
    torques_of = {}
    for v, slug in cells:
        torques_of.setdefault(slug, []).append(v)
    groups = [g for slug in GROUPS if slug in torques_of for g in fig7_map_run.make_groups(
        torques_of[slug], ALGORITHMS, strategy_of, args.runs, args.seed, keep={slug})]
    variants = list({v["index"]: v for v, _ in cells}.values())
    d, timing = fig7_map_run.run_groups(groups, variants, args)
    out = {}
    for v, slug in cells:
        m = (d["group"] == slug) & (d["variant_index"] == v["index"])
        arrays = {k: d[k][m] for k in CELL_ARRAYS[:-1]}
        out[v["index"], slug] = dict(arrays, final_mean_sample_return=d["mean_curve"][m, -1])
    return out, timing


def write_cell(path: Path, arrays: dict, proto: dict, meta: dict) -> None:
    """The cell's file, written whole or not at all (a stopped call leaves no partial cell)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial.npz")
    np.savez_compressed(tmp, **arrays, protocol=json.dumps(proto),
                        meta=json.dumps(meta, default=records.json_default))
    os.replace(tmp, path)


def run_pending(args, todo) -> None:
    """Run ``todo`` ``--loop-cells`` at a time, writing every cell when its loop ends."""
    for start in range(0, len(todo), args.loop_cells):
        cells = todo[start:start + args.loop_cells]
        meta = records.metadata(args)
        t0 = time.perf_counter()
        results, timing = run_loop(cells, args)
        timing = {**timing, "total_s": time.perf_counter() - t0, "cells_in_loop": len(cells)}
        for v, slug in cells:
            write_cell(cell_path(args.out, v, slug), results[v["index"], slug],
                       protocol(args, v), {**meta, "timing": timing})
            print(f"[{EXPERIMENT}] {v['name']} {slug}: written ({timing['total_s']:.0f} s "
                  f"for {len(cells)} cell(s))", flush=True)


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=30,
                        evaluations=100_000, log_points=100)
    p.add_argument("--torques", default="all",
                   help=f"'all' or a comma list of torque indices 0-{NUM_TORQUES - 1}")
    p.add_argument("--algorithms", default="all",
                   help="'all' or a comma list of " + ", ".join(GROUPS))
    p.add_argument("--loop-cells", type=cli.positive_int, default=len(GROUPS),
                   help="cells per compiled loop (default 5: a torque's cells, as the map's "
                        "loop; 1: a loop per cell; 25: the whole sweep, for a GPU)")
    p.add_argument("--max-cells", type=cli.positive_int, default=None,
                   help="run at most this many pending cells, then report")
    add_loop_options(p)
    return p


def select(args, variants) -> tuple[list[dict], list[str]]:
    """The variants and algorithm slugs that ``--torques`` and ``--algorithms`` name."""
    vs = variants if args.torques == "all" else [variants[int(t)]
                                                 for t in args.torques.split(",") if t]
    slugs = list(GROUPS) if args.algorithms == "all" else args.algorithms.split(",")
    unknown = set(slugs) - set(GROUPS)
    if unknown:
        raise SystemExit(f"unknown algorithm cells {sorted(unknown)}; choose from {GROUPS}")
    return vs, slugs


def main(argv=None):
    args = cli.parse_args(build_parser(), argv,
                          quick=dict(runs=2, evaluations=400, log_points=4))
    variants = design(args.quick)
    todo = pending(args, *select(args, variants))
    run_pending(args, todo[:args.max_cells])
    meta = records.metadata(args, variants=variants, rates=dict(paper.FIG7_RATES))
    summary = report.report(args.out, variants, band(), read_cells(args.out, variants),
                            registered_runs=30)
    records.write_manifest(args.out, meta, figure="fig7", experiment=EXPERIMENT)
    return summary


def read_cells(out: Path, variants) -> dict:
    """Every finished cell of the design in ``out``: (torque index, slug) -> (arrays, meta)."""
    cells = {}
    for v in variants:
        for slug in GROUPS:
            path = cell_path(out, v, slug)
            if path.exists():
                arrays, _, meta = read_cell(path)
                cells[v["torque_index"], slug] = arrays, meta
    return cells


if __name__ == "__main__":
    main()
