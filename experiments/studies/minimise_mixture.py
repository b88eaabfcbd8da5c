"""Remedies for SyS-MPGPE minimising 200-D Rastrigin (the registered study of
``docs/research/minimise_mixture.md``).

Every *setting* (SyS-MPGPE options and post-step transforms, :data:`SETTINGS`) runs as two
*cells*, minimise and maximise, at the Fig. 2 step sizes, 200-D, 2·10⁵ evaluations per run,
one symmetric pair per update. Cell c (its index in :data:`SETTINGS` × ``DIRECTIONS``) uses
``fold_in(key(seed), c)``, so a cell's numbers do not depend on which other cells ran.
Each cell's runs are one vmapped ``jpgpe.optimize`` call.

Writes to ``--out``: ``cells.csv`` (one row per cell), ``runs.csv`` (one row per run:
final best, centre value, reached), ``summary.json``, ``final_best.png``, ``manifest.json``.

    # the registered runs (CPU): the candidate at 100 runs, the ablations at 20
    python -m experiments.studies.minimise_mixture --settings remedy --runs 100 \
        --out results/minimise_mixture/candidate
    python -m experiments.studies.minimise_mixture --runs 20 --out results/minimise_mixture/ablation \
        --settings default,S_all,prune,wide,wide_bounded,wide_prune,remedy_S_pos
    python -m experiments.studies.minimise_mixture --quick
"""
from __future__ import annotations

import csv
import time

import numpy as np

from experiments import paper
from experiments.lib import cli, plots, records

EXPERIMENT = "minimise_mixture"
SIZES = paper.FIGURES["fig2"]
#: the pruning threshold τ, fixed before the registered runs (8-run pilots, see the record)
PRUNE_BELOW = 0.08
_S_ALL = dict(sigma_positive_only=False)
_REMEDY = dict(init_std="interval", bound_means=True, prune=PRUNE_BELOW)
#: setting name -> SyS-MPGPE options on top of the Fig. 2 step sizes (registered order);
#: the keys ``bound_means`` (True) and ``prune`` (τ) stand for the post-step transforms
#: ``jpgpe.transforms.bound_means()`` and ``jpgpe.transforms.prune(τ)``
SETTINGS = {
    "remedy": {**_S_ALL, **_REMEDY},
    "default": {},
    "S_all": _S_ALL,
    "prune": dict(_S_ALL, prune=PRUNE_BELOW),
    "wide": dict(_S_ALL, init_std="interval"),
    "wide_bounded": dict(_S_ALL, init_std="interval", bound_means=True),
    "wide_prune": dict(_S_ALL, init_std="interval", prune=PRUNE_BELOW),
    "remedy_S_pos": dict(_REMEDY),
}
DIRECTIONS = ("minimise", "maximise")


def build_parser():
    p = cli.figure_parser(SIZES, EXPERIMENT, __doc__, module=__spec__.name)
    cli.add_dims_option(p, SIZES)
    p.add_argument("--settings", default=",".join(SETTINGS),
                   help=f"comma-separated subset of {', '.join(SETTINGS)}")
    return p


def build(options: dict, dims: int):
    """The Fig. 2 SyS-MPGPE with ``options`` (a :data:`SETTINGS` value): constructor
    options, and the transforms that ``bound_means``/``prune`` name, chained in that order."""
    from jpgpe import transforms

    options = dict(options)
    steps = [transforms.bound_means()] if options.pop("bound_means", False) else []
    threshold = options.pop("prune", None)
    if threshold is not None:
        steps.append(transforms.prune(threshold))
    strategy = SIZES.strategy("SysMPGPE", num_params=dims, **options)
    return transforms.chain(strategy, *steps) if steps else strategy


def run_cell(args, index: int, setting: str, direction: str) -> tuple[dict, dict]:
    """One cell's runs: ``(row, per-run arrays)``."""
    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    maximize = direction == "maximise"
    strategy = build(SETTINGS[setting], args.dims)
    t = time.time()
    res = jpgpe.optimize(strategy, ras.rastrigin, jax.random.fold_in(jax.random.key(args.seed), index),
                         num_evaluations=args.evaluations, num_runs=args.runs,
                         maximize=maximize, num_log_points=args.log_points,
                         progress=not args.no_progress)
    wall = time.time() - t
    best, centre = np.asarray(res.best_reward), np.asarray(res.center_reward[:, -1])
    threshold = ras.reach_threshold(args.dims, maximize=maximize)
    reached = best >= threshold if maximize else best <= threshold
    lo, hi = bootstrap_median(best, args.seed)
    row = dict(cell=index, setting=setting, direction=direction, runs=args.runs,
               median_best=float(np.median(best)), median_ci95_lo=lo, median_ci95_hi=hi,
               below_10=int((best < 10.0).sum()), q25_best=float(np.quantile(best, 0.25)),
               q75_best=float(np.quantile(best, 0.75)), min_best=float(best.min()),
               max_best=float(best.max()), median_centre=float(np.median(centre)),
               reached=int(reached.sum()), threshold=threshold, wall_s=round(wall, 1),
               options=repr(SETTINGS[setting]))
    return row, dict(best=best, centre=centre, reached=reached)


def bootstrap_median(values, seed: int, resamples: int = 2000) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the median (``resamples`` draws, ``seed``)."""
    rng = np.random.default_rng(seed)
    draws = rng.choice(values, size=(resamples, len(values)), replace=True)
    return tuple(float(q) for q in np.quantile(np.median(draws, axis=1), [0.025, 0.975]))


def judge(rows: list[dict]) -> dict:
    """The registered criteria per setting: min median best < 10, max reached in all runs."""
    out = {}
    for setting in dict.fromkeys(r["setting"] for r in rows):
        cells = {r["direction"]: r for r in rows if r["setting"] == setting}
        mn, mx = cells.get("minimise"), cells.get("maximise")
        out[setting] = dict(
            minimise_median_below_10=None if mn is None else mn["median_best"] < 10.0,
            minimise_marginal=None if mn is None else mn["median_ci95_lo"] < 10.0 <= mn["median_ci95_hi"],
            minimise_all_below_10=None if mn is None else mn["max_best"] < 10.0,
            maximise_all_reached=None if mx is None else mx["reached"] == mx["runs"])
        out[setting]["goal_met"] = (out[setting]["minimise_median_below_10"] is True
                                    and out[setting]["maximise_all_reached"] is True)
    return out


def write_outputs(args, meta, rows, per_run) -> None:
    fields = list(rows[0])
    with open(args.out / "cells.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fields)
        w.writeheader()
        w.writerows(rows)
    with open(args.out / "runs.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["setting", "direction", "run", "final_best", "final_centre", "reached"])
        for (setting, direction), v in per_run.items():
            for i, (b, c, r) in enumerate(zip(v["best"], v["centre"], v["reached"])):
                w.writerow([setting, direction, i, f"{b:.6g}", f"{c:.6g}", int(r)])
    plot(args.out / "final_best.png", rows, per_run, args.dims)
    records.write_summary(args.out, meta, rows, figure="study", experiment=EXPERIMENT,
                          criteria=judge(rows))


def plot(path, rows, per_run, n: int) -> None:
    from jpgpe.tasks import rastrigin as ras

    plt = plots.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, direction in zip(axes, DIRECTIONS):
        names = [r["setting"] for r in rows if r["direction"] == direction]
        data = [per_run[(s, direction)]["best"] for s in names]
        if direction == "maximise":
            data = [d / ras.rastrigin_max(n) for d in data]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=20)
        if direction == "minimise":
            ax.set_yscale("log")
            ax.axhline(10.0, color="r", lw=0.8, ls="--")
            ax.set_ylabel("final best f (lower is better)")
        else:
            ax.axhline(ras.REACH_FRACTION, color="r", lw=0.8, ls="--")
            ax.set_ylabel("final best f / max")
        ax.set_title(f"SyS-MPGPE, {direction}, {n}-D, Fig. 2 α")
    fig.tight_layout()
    plots.save(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(dims=SIZES.num_params, log_points=100),
                          quick=SIZES.quick)
    chosen = [s.strip() for s in args.settings.split(",") if s.strip()]
    if not chosen or any(s not in SETTINGS for s in chosen):
        parser.error(f"--settings must be a comma-separated subset of {', '.join(SETTINGS)}, "
                     f"got {args.settings!r}")
    meta = records.metadata(args, task=f"rastrigin-{args.dims}d", rates=dict(paper.FIG2_RATES))
    rows, per_run = [], {}
    for s_index, setting in enumerate(SETTINGS):
        if setting not in chosen:
            continue
        for d_index, direction in enumerate(DIRECTIONS):
            row, arrays = run_cell(args, 2 * s_index + d_index, setting, direction)
            rows.append(row)
            per_run[(setting, direction)] = arrays
            print({k: row[k] for k in ("setting", "direction", "median_best", "min_best",
                                       "max_best", "reached", "wall_s")}, flush=True)
            write_outputs(args, meta, rows, per_run)  # every finished cell is on disk
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows}


if __name__ == "__main__":
    main()
