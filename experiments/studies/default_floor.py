"""The factor floor's default: −1 (the author's mixture code) or none.

The registered study of ``docs/research/defaults.md``. Three checks, all needed to adopt no
floor as the default:

* (a), (b): the readings factorial's pilot (``--pilot``, its ``cells.csv``): SyS-MPGPE in
  the four (α, direction) combinations and MPGPE at Fig. 2 α maximising, default reading,
  no floor against −1;
* (c): SyS-MPGPE on the PyBrain pendulum at K = 5 and 10 (Fig. 7's step sizes), 30 runs
  per arm, both arms of a K with the same keys; outcome the final centres that balance.

Writes ``arms.csv``, ``summary.json`` (every number and each check's verdict),
``default_floor.png`` and ``manifest.json`` to ``--out`` (default ``results/default_floor``).

    python -m experiments.studies.default_floor          # the registered check (CPU: ~5 min)
    python -m experiments.studies.default_floor --quick
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from experiments import paper
from experiments.lib import cli, plots, records, tables
from experiments.studies.fig7_map_report import fisher_greater

EXPERIMENT = "default_floor"
ARMS = {"floor -1": dict(min_factor=-1.0), "no floor": dict(min_factor=-math.inf)}
DEFAULT_READING = dict(sigma_rule="pos", normaliser="best", baseline="after")
TIE = 0.001  # (a): quality ties
MPGPE_QUALITY_MARGIN = 0.01  # (b)
ALPHA = 0.05  # (c): one-sided Fisher p below this means "no floor is worse"
#: check (c)'s pendulum: mixture sizes and the budget per run
PENDULUM_COMPONENTS = (5, 10)
PENDULUM_EVALUATIONS = 100_000


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=30,
                        evaluations=PENDULUM_EVALUATIONS, log_points=100)
    p.add_argument("--pilot", type=Path, default=Path("results/readings_factorial_pilot_r10"),
                   help="the readings factorial's folder for checks (a) and (b)")
    p.add_argument("--sphere", action="store_true",
                   help="run only the post-hoc (not registered) 4-D sphere check by sampling "
                        "scheme and write sphere.json")
    return p


#: the post-hoc check: (label, strategy name, constructor arguments)
SPHERE_ARMS = (("MPGPE", "MPGPE", dict(num_components=3)),
               ("SyS-MPGPE", "SysMPGPE", dict(num_components=3)),
               ("PGPE", "PGPE", {}), ("PGPE baseline", "PGPE", dict(sampling="baseline")))


def sphere_check(runs: int = 20, evaluations: int = 4000) -> list[dict]:
    """Post-hoc, not registered: minimise (x + 1)² + 3 in 4-D from (−3, 3), α = 0.2, each
    strategy with the floor at −1 and at −∞; the gap of the best value to the minimum."""
    import jax
    import jpgpe

    def sphere(x):
        return ((x + 1.0) ** 2).sum(-1) + 3.0

    rows = []
    for label, name, kwargs in SPHERE_ARMS:
        for floor in (-1.0, -math.inf):
            s = jpgpe.STRATEGIES[name](4, (-3.0, 3.0), min_factor=floor, **kwargs)
            res = jpgpe.optimize(s, sphere, jax.random.key(1), num_evaluations=evaluations,
                                 num_runs=runs, maximize=False, num_log_points=5, progress=False)
            gap = np.asarray(res.best_reward, np.float64) - 3.0
            rows.append(dict(strategy=label, floor="-1" if floor == -1.0 else "none", runs=runs,
                             median_gap=float(np.median(gap)),
                             max_gap=float(gap.max())))
    return rows


def _pilot_cells(folder: Path) -> dict:
    """The pilot's default-reading cells: (algorithm, floor, alpha, direction) -> row."""
    path = folder / "cells.csv"
    if not path.exists():
        return {}
    out = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            if all(r[k] == v for k, v in DEFAULT_READING.items()) and r["init_sigma"] in ("cell", "-"):
                out[r["algorithm"], r["floor"], r["alpha"], r["direction"]] = r
    return out


def check_rastrigin(cells: dict) -> tuple[dict, dict]:
    """Checks (a) (SyS-MPGPE, four combinations) and (b) (MPGPE, Fig. 2 α maximising)."""
    a_rows, ok = [], True
    for alpha in ("fig2", "standard"):
        for d in ("max", "min"):
            lo, no = cells.get(("SysMPGPE", "-1", alpha, d)), cells.get(("SysMPGPE", "none", alpha, d))
            if lo is None or no is None:
                return {"verdict": "undecided"}, {"verdict": "undecided"}
            q1, q0 = float(lo["final_quality_median"]), float(no["final_quality_median"])
            a_rows.append(dict(alpha=alpha, direction=d, floor_m1=q1, no_floor=q0))
            ok &= q0 >= q1 - TIE
    check_a = dict(cells=a_rows, verdict="holds" if ok else "fails")
    lo, no = cells.get(("MPGPE", "-1", "fig2", "max")), cells.get(("MPGPE", "none", "fig2", "max"))
    if lo is None or no is None:
        return check_a, {"verdict": "undecided"}
    b = dict(reached_floor_m1=int(lo["reached"]), reached_no_floor=int(no["reached"]),
             quality_floor_m1=float(lo["final_quality_median"]),
             quality_no_floor=float(no["final_quality_median"]))
    holds = (b["reached_no_floor"] >= b["reached_floor_m1"] - 1
             and b["quality_no_floor"] >= b["quality_floor_m1"] - MPGPE_QUALITY_MARGIN)
    return check_a, dict(b, verdict="holds" if holds else "fails")


def balance_threshold() -> float:
    """The PyBrain pendulum's return at which a final centre balances."""
    from jpgpe.tasks.pendulum import pybrain_pendulum

    return paper.BALANCE_FRACTION * pybrain_pendulum(simulator="analytic").num_steps


def pendulum_centres(args, key) -> dict:
    """SyS-MPGPE on the PyBrain pendulum at each K: one ``optimize_together`` call per K,
    every arm of :data:`ARMS` with the same keys.

    Returns ``{(K, arm): final centres' returns (runs,)}``.
    """
    import jax
    import jpgpe
    from jpgpe.tasks.pendulum import pybrain_pendulum

    task = pybrain_pendulum(simulator="analytic")
    out = {}
    for k in PENDULUM_COMPONENTS:
        group = [jpgpe.SysMPGPE(3, task.init_interval, num_components=k,
                                **paper.FIG7_RATES, **arm) for arm in ARMS.values()]
        results = jpgpe.optimize_together(
            group, task, [jax.random.fold_in(key, k)] * len(group),
            num_evaluations=args.pendulum_evaluations, num_runs=args.pendulum_runs,
            num_log_points=args.log_points, progress=cli.progress_enabled(args))
        for arm, strategy, res in zip(ARMS, group, results):
            out[k, arm] = np.asarray(task.rollout(strategy.center(res.final_state)))
    return out


def check_pendulum(args, key) -> tuple[list[dict], dict]:
    """Check (c): both arms at each K, and the one-sided Fisher test that −1 balances more."""
    threshold = balance_threshold()
    centres = pendulum_centres(args, key)
    rows = [dict(K=k, arm=arm, runs=int(c.size), balancing=int((c >= threshold).sum()),
                 mean_return=float(c.mean()), sd_return=float(c.std()))
            for (k, arm), c in centres.items()]
    per_k, ok = {}, True
    for k in PENDULUM_COMPONENTS:
        m1, no = (next(r for r in rows if r["K"] == k and r["arm"] == a) for a in ARMS)
        p = fisher_greater(m1["balancing"], m1["runs"], no["balancing"], no["runs"])
        per_k[f"K={k}"] = dict(floor_m1=m1["balancing"], no_floor=no["balancing"], p=p)
        ok &= p >= ALPHA
    return rows, dict(per_k=per_k, verdict="holds" if ok else "fails")


def plot(path: Path, rows: list[dict]) -> None:
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ks = sorted({r["K"] for r in rows})
    for j, arm in enumerate(ARMS):
        got = [next(r["balancing"] for r in rows if r["K"] == k and r["arm"] == arm) for k in ks]
        ax.bar(np.arange(len(ks)) + 0.38 * (j - 0.5), got, 0.38, label=arm)
    ax.set_xticks(range(len(ks)), [f"SyS-MPGPE K = {k}" for k in ks])
    ax.set_ylabel(f"final centres balancing (of {rows[0]['runs']})")
    ax.set_title("PyBrain pendulum: the factor floor")
    ax.legend()
    fig.tight_layout()
    plots.save(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, quick=dict(runs=2, evaluations=400, log_points=4))
    args.pendulum_runs, args.pendulum_evaluations = args.runs, args.evaluations
    if args.sphere:
        rows = sphere_check(runs=2 if args.quick else 20)
        tables.print_table(rows, title="default_floor: 4-D sphere (post-hoc)")
        records.write_json(args.out / "sphere.json", dict(rows=rows, meta=records.metadata(args)))
        return {"sphere": rows}
    import jax

    meta = records.metadata(args, registration="docs/research/defaults.md")
    check_a, check_b = check_rastrigin(_pilot_cells(args.pilot))
    rows, check_c = check_pendulum(args, jax.random.fold_in(jax.random.key(args.seed), 2))
    verdicts = [check_a["verdict"], check_b["verdict"], check_c["verdict"]]
    adopt = "adopt" if all(v == "holds" for v in verdicts) else (
        "undecided" if "undecided" in verdicts else "keep -1")
    records.write_csv(args.out / "arms.csv", rows)
    plot(args.out / "default_floor.png", rows)
    tables.print_table(rows, title="default_floor: pendulum arms")
    print(f"(a) {check_a['verdict']}  (b) {check_b['verdict']}  (c) {check_c['verdict']}"
          f"  -> {adopt}")
    summary = dict(a=check_a, b=check_b, c=check_c, decision=adopt, meta=meta)
    records.write_json(args.out / "summary.json", summary)
    records.write_manifest(args.out, meta, figure="study", experiment=EXPERIMENT)
    return summary


if __name__ == "__main__":
    main()
