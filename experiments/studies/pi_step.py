"""The KL-matched step size for π against the paper's hand-set α_π (issue 15, item 5).

Pre-registered in docs/lab-notes/PI_STEP_PREREGISTRATION.md: SyS-MPGPE with
``pi_step="kl_matched"`` (α_π = 2 α_σ / √(K − 1)) against the paper's α_π on the Fig. 5
grid (200-D Rastrigin, maximise), Fig. 3's minimising task at two rates, and the PyBrain
pendulum of the Fig. 7 map at K = 5 and 10. Each arm of a task is one vmapped
``jpgpe.optimize`` call (the step sizes per run, traced); the arms of a task share their
keys. Writes ``arms.csv`` (one row per arm), ``summary.json`` (arms and verdicts),
``pi_step.png`` and ``manifest.json``.

    python -m experiments.studies.pi_step                 # the registered sizes (CPU: ~30 min)
    python -m experiments.studies.pi_step --quick
"""
from __future__ import annotations

import numpy as np

from experiments import paper
from experiments.lib import cli, records, runs, tables
from experiments.studies.fig7_map_report import fisher_greater

EXPERIMENT = "pi_step"
PAPER_RATIO = 0.5  # α_π / α of Figs. 2-4
REPORTED_RATIO = 1.0  # the Fig. 5 grid's second ratio (reported, not in the verdict)
MIN_RATES = (0.2, 0.0125)  # Fig. 3's rates and Fig. 2's, α_π = α / 2
PENDULUM = dict(lr_mu=0.05, lr_sigma=0.025, lr_pi=0.025, components=(5, 10),
                evaluations=100_000)


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=20,
                        evaluations=200_000, log_points=100)
    p.add_argument("--pendulum-runs", type=cli.positive_int, default=None,
                   help="runs per pendulum arm (default 30)")
    p.add_argument("--parts", default="grid,min,pendulum",
                   help="comma-separated subset of grid,min,pendulum")
    p.add_argument("--dims", type=cli.positive_int, default=None, help="Rastrigin n (200)")
    return p


def _arm_hyperparams(strategy, alphas: np.ndarray, ratio: float):
    """Per-run hyperparameters: α_μ = α_σ = ``alphas``, α_π = ``ratio`` · α."""
    return strategy.default_hyperparams()._replace(
        lr_mu=alphas, lr_sigma=alphas, lr_pi=ratio * alphas)


def rastrigin_arms(args, key, alphas, maximize: bool, task: str) -> list[dict]:
    """The paper arm, the rule arm (and on the grid the α_π = α arm) over ``alphas``."""
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    per_run = np.repeat(np.asarray(alphas, np.float32), args.runs)
    arms = [("paper", PAPER_RATIO, "fixed")]
    arms += [("ratio1", REPORTED_RATIO, "fixed")] if task == "grid" else []
    arms += [("rule", PAPER_RATIO, "kl_matched")]
    threshold = ras.reach_threshold(n, maximize=maximize)
    rows = []
    for arm, ratio, rule in arms:
        strategy = paper.FIGURES["fig5"].strategy("SysMPGPE", num_params=n, pi_step=rule)
        res = jpgpe.optimize(strategy, ras.rastrigin, key, num_evaluations=args.evaluations,
                             num_runs=per_run.size, maximize=maximize,
                             hyperparams=_arm_hyperparams(strategy, per_run, ratio),
                             num_log_points=args.log_points, progress=cli.progress_enabled(args))
        c = runs.curves_of(res)
        best = c["best_reward"].reshape(len(alphas), args.runs)
        reach = runs.first_reach(c["evaluations"], c["best_so_far"], threshold,
                                 maximize).reshape(len(alphas), args.runs)
        for i, a in enumerate(alphas):
            rows.append(_row(task, f"alpha={a:g}", arm, best[i], reach[i] if maximize else None,
                             maximize, strategy, ratio * a if rule == "fixed" else None))
    return rows


def _row(task, cell, arm, values, reach, maximize, strategy, lr_pi) -> dict:
    row = {"task": task, "cell": cell, "arm": arm, "runs": int(values.size),
           "pi_step": strategy.pi_step, "lr_pi": lr_pi, "maximize": maximize,
           "mean": float(values.mean()), "sd": float(values.std()),
           "median": float(np.median(values))}
    if reach is not None:
        ok = np.isfinite(reach)
        row.update(successes=int(ok.sum()),
                   reach_mean=float(reach[ok].mean()) if ok.any() else None,
                   reach_sd=float(reach[ok].std()) if ok.any() else None)
    return row


def balance_threshold() -> float:
    """The PyBrain pendulum's return at which a final centre balances."""
    from jpgpe.tasks.pendulum import pybrain_pendulum

    return paper.BALANCE_FRACTION * pybrain_pendulum(simulator="analytic").num_steps


def pendulum_centres(args, key, arms: dict) -> dict:
    """SyS-MPGPE on the PyBrain pendulum at each K: one ``optimize_together`` call per K,
    every arm (name -> extra constructor arguments) with the same keys.

    Returns ``{(K, arm): (strategy, final centres' returns (runs,))}``.
    """
    import jax
    import jpgpe
    from jpgpe.tasks.pendulum import pybrain_pendulum

    task = pybrain_pendulum(simulator="analytic")
    rates = {k: PENDULUM[k] for k in ("lr_mu", "lr_sigma", "lr_pi")}
    out = {}
    for k in PENDULUM["components"]:
        group = [jpgpe.SysMPGPE(3, task.init_interval, num_components=k,
                                **{"min_factor": paper.PAPER_MIN_FACTOR, **rates, **extra})
                 for extra in arms.values()]
        results = jpgpe.optimize_together(
            group, task, [jax.random.fold_in(key, k)] * len(group),
            num_evaluations=args.pendulum_evaluations, num_runs=args.pendulum_runs,
            num_log_points=args.log_points, progress=cli.progress_enabled(args))
        for arm, strategy, res in zip(arms, group, results):
            out[k, arm] = strategy, np.asarray(task.rollout(strategy.center(res.final_state)))
    return out


def pendulum_arms(args, key) -> list[dict]:
    """Paper and rule arms of the PyBrain pendulum at each K, in one call per K."""
    threshold = balance_threshold()
    centres = pendulum_centres(args, key, {"paper": dict(pi_step="fixed"),
                                           "rule": dict(pi_step="kl_matched")})
    rows = []
    for (k, arm), (strategy, centre) in centres.items():
        row = _row("pendulum", f"K={k}", arm, centre, None, True, strategy,
                   PENDULUM["lr_pi"] if arm == "paper" else None)
        row["successes"] = int((centre >= threshold).sum())
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- verdicts


def verdict(paper: dict, rule: dict) -> dict:
    """The registered comparison of one cell (§4 of the pre-registration)."""
    sign = 1.0 if paper["maximize"] else -1.0
    gain = sign * (rule["mean"] - paper["mean"])
    spread = paper["sd"]
    out = {"task": paper["task"], "cell": paper["cell"], "gain": gain, "spread": spread}
    worse, better = gain < -spread, gain > spread
    if paper["maximize"] and "successes" in paper:
        a, b, n1, n2 = rule["successes"], paper["successes"], rule["runs"], paper["runs"]
        out["p_rule_more"] = fisher_greater(a, n1, b, n2)
        out["p_rule_fewer"] = fisher_greater(b, n2, a, n1)
        worse |= out["p_rule_fewer"] < 0.05
        better |= out["p_rule_more"] < 0.05
        if a == n1 and b == n2 and rule.get("reach_mean") is not None:
            faster = paper["reach_mean"] - rule["reach_mean"]
            better |= faster > (paper["reach_sd"] or 0.0)
            out["faster_by"] = faster
    out.update(worse=bool(worse), better=bool(better))
    return out


def verdicts(rows) -> tuple[list[dict], dict]:
    """Per-cell verdicts and the claim (no cell worse, at least one better)."""
    by = {(r["task"], r["cell"], r["arm"]): r for r in rows}
    cells = [verdict(by[(t, c, "paper")], by[(t, c, "rule")])
             for (t, c, arm) in by if arm == "paper" and (t, c, "rule") in by]
    worse = [f"{v['task']} {v['cell']}" for v in cells if v["worse"]]
    better = [f"{v['task']} {v['cell']}" for v in cells if v["better"]]
    return cells, {"cells": len(cells), "worse": worse, "better": better,
                   "claim_holds": not worse and bool(better)}


def plot(path, rows) -> None:
    """Each cell's arms: mean ± sd of the outcome, one panel per task."""
    from experiments.lib import plots

    plt = plots.pyplot()
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.6), dpi=110,
                             squeeze=False)
    colours = {"paper": "tab:blue", "ratio1": "tab:gray", "rule": "tab:red"}
    for ax, task in zip(axes[0], tasks):
        mine = [r for r in rows if r["task"] == task]
        cells = list(dict.fromkeys(r["cell"] for r in mine))
        for r in mine:
            x = cells.index(r["cell"]) + {"paper": -0.2, "ratio1": 0.0, "rule": 0.2}[r["arm"]]
            ax.errorbar(x, r["mean"], yerr=r["sd"], fmt="o", color=colours[r["arm"]],
                        label=r["arm"], ms=4, capsize=2)
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles))
        ax.legend(list(unique.values()), list(unique), fontsize=7)
        ax.set_xticks(range(len(cells)), cells, rotation=30, fontsize=7)
        ax.set_title(task, fontsize=9)
        ax.set_ylabel({"pendulum": "final centre return"}.get(task, "final best f"))
        if task == "min":
            ax.set_yscale("log")
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(dims=200, pendulum_runs=30),
                          quick=dict(runs=2, evaluations=400, log_points=4, dims=10,
                                     pendulum_runs=2))
    args.pendulum_evaluations = 400 if args.quick else PENDULUM["evaluations"]
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    if not parts or set(parts) - {"grid", "min", "pendulum"}:
        parser.error(f"--parts must be a subset of grid,min,pendulum, got {args.parts!r}")
    import jax

    key = jax.random.key(args.seed)
    meta = records.metadata(args, registration="docs/lab-notes/PI_STEP_PREREGISTRATION.md")
    rows = []
    if "grid" in parts:
        rows += rastrigin_arms(args, jax.random.fold_in(key, 0), paper.FIG5_LRS, True, "grid")
    if "min" in parts:
        rows += rastrigin_arms(args, jax.random.fold_in(key, 1), MIN_RATES, False, "min")
    if "pendulum" in parts:
        rows += pendulum_arms(args, jax.random.fold_in(key, 2))
    cells, claim = verdicts(rows)
    records.write_csv(args.out / "arms.csv", rows)
    plot(args.out / "pi_step.png", rows)
    tables.print_table(rows, columns=["task", "cell", "arm", "runs", "mean", "sd",
                                      "successes", "reach_mean"], title="pi_step: arms")
    tables.print_table(cells, title="pi_step: verdicts (rule vs paper)")
    print(f"claim holds: {claim['claim_holds']} (worse: {claim['worse']}, better: "
          f"{claim['better']})")
    summary = {"arms": rows, "verdicts": cells, "claim": claim, "meta": meta}
    records.write_json(args.out / "summary.json", summary)
    records.write_manifest(args.out, meta, figure="issue 15 item 5", experiment=EXPERIMENT)
    return summary


if __name__ == "__main__":
    main()
