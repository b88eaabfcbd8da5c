"""Fig. 6: SyS-MPGPE maximising the n-D Rastrigin function for n = 20, 200, 2000.

Paper: meta-parameters halved per factor 10 of n (alpha_mu = alpha_sigma = 0.025,
alpha_pi = 0.0125 at 20-D, ..., 0.00625 / 0.003125 at 2000-D); the evaluations needed to
converge grow about 6.5x per 10x dimensions (sublinearly).

Here alpha_mu(n) = --lr20 * 0.5 ** log10(n / 20) and alpha_pi = alpha_mu / 2 (any n, so
points between the decades work too). "Converged" = reached a global maximum, defined once
for all figures: the best sample so far is >= 99.9 % of n * MAX_1D. The budget per run is
--evaluations at 200-D, scaled by --budget-growth per factor 10 of n.

Writes to --out: ``n<dims>.{npz,csv,json}`` per n, ``summary.json`` (evaluations to
converge per n and the growth factor per 10x n), ``fig6.png`` (curves as fraction of the
maximum) and ``fig6_scaling.png`` (evaluations to converge vs n, log-log).

    python -m experiments.fig6_dimensions                  # paper size
    python -m experiments.fig6_dimensions --quick          # seconds
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

EXPERIMENT = "fig6_dimensions"
QUICK = dict(runs=4, evaluations=200_000, log_points=50, dims="5,10,20", budget_growth=4.0)


def build_parser():
    p = common.make_parser(EXPERIMENT, __doc__, runs=100, evaluations=400_000, log_points=500)
    p.add_argument("--dims", default=None,
                   help="dimensions n, comma-separated (default 20,200,2000)")
    p.add_argument("--lr20", type=common.positive_float, default=0.025,
                   help="alpha_mu = alpha_sigma at 20-D (default 0.025); halved per 10x n")
    p.add_argument("--budget-growth", type=common.positive_float, default=None,
                   help="budget factor per 10x n around --evaluations at 200-D (default 8)")
    p.add_argument("--components", type=common.positive_int, default=10,
                   help="Gaussians per parameter (default 10)")
    return p


def meta_params(n: int, lr20: float = 0.025) -> tuple[float, float]:
    """(alpha_mu = alpha_sigma, alpha_pi) at n dimensions: halved per factor 10 of n."""
    lr = lr20 * 0.5 ** math.log10(n / 20.0)
    return lr, lr / 2.0


def budget(n: int, at200: int, growth: float, population: int = 2) -> int:
    """Evaluations per run at n dimensions (a multiple of the population size)."""
    e = at200 * growth ** math.log10(n / 200.0)
    return max(population, int(round(e / population)) * population)


def growth_per_decade(dims, evals) -> float | None:
    """10 ** slope of the least-squares line through (log10 n, log10 evaluations)."""
    import numpy as np

    pts = [(math.log10(d), math.log10(e)) for d, e in zip(dims, evals)
           if e is not None and e > 0]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(10 ** np.polyfit(x, y, 1)[0])


def main(argv=None) -> dict:
    parser = build_parser()
    args = common.parse_args(parser, argv, quick=QUICK,
                             defaults=dict(dims="20,200,2000", budget_growth=8.0))
    try:
        dims = sorted(set(common.int_list(args.dims)))
    except Exception as e:
        parser.error(f"--dims: {e}")

    import jax
    import numpy as np
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    meta = common.metadata(args, task="rastrigin-nd", goal="maximise",
                           reach_definition="best sample so far >= 0.999 * n * MAX_1D")
    key = jax.random.PRNGKey(args.seed)
    rows, fractions = [], {}
    for i, n in enumerate(dims):
        lr, lr_pi = meta_params(n, args.lr20)
        strategy = jpgpe.SysMPGPE(n, (-ras.BOUND, ras.BOUND), num_components=args.components,
                                  num_pairs=1, lr_mu=lr, lr_sigma=lr, lr_pi=lr_pi)
        evals = budget(n, args.evaluations, args.budget_growth, strategy.population_size)
        res, s = common.run_and_save(args, f"n{n}", strategy, ras.rastrigin,
                                     key=jax.random.fold_in(key, n), meta=meta, maximize=True,
                                     threshold=ras.reach_threshold(n), evaluations=evals,
                                     extra={"dims": n, "lr_mu": lr, "lr_sigma": lr,
                                            "lr_pi": lr_pi, "budget": evals})
        c = common.curves_of(res)
        fractions[f"n={n} (lr {lr:.4g}/{lr_pi:.4g})"] = {
            "evaluations": c["evaluations"],
            **{k: c[k] / ras.rastrigin_max(n) for k in ("mean_reward", "best_so_far", "center_reward")}}
        reach = s["reach_best_so_far"]
        ev = reach["evaluations"]
        rows.append({"dims": n, "lr_mu=lr_sigma": lr, "lr_pi": lr_pi, "budget": evals,
                     "runs": s["runs"], "reached": f"{reach['reached']}/{reach['runs']}",
                     "evals_mean": ev["mean"], "evals_median": ev["median"],
                     "evals_min": ev["min"], "evals_max": ev["max"],
                     "final_best": s["final_best_so_far"]["mean"] / ras.rastrigin_max(n),
                     "wall_s": s["wall_s"]})
    # growth of the evaluations to converge per factor 10 of n
    ds = [r["dims"] for r in rows]
    growth = {"fit_mean": growth_per_decade(ds, [r["evals_mean"] for r in rows]),
              "fit_median": growth_per_decade(ds, [r["evals_median"] for r in rows]),
              "pairwise_mean": [
                  {"from": a["dims"], "to": b["dims"],
                   "per_decade": (b["evals_mean"] / a["evals_mean"]) **
                                 (1.0 / math.log10(b["dims"] / a["dims"]))}
                  for a, b in zip(rows, rows[1:]) if a["evals_mean"] and b["evals_mean"]],
              "paper": 6.5,
              "note": "only runs that reached the maximum count in the means; see 'reached'"}

    common.plot_curves(args.out / "fig6.png", fractions, hline=1.0, hline_label="maximum",
                       title="Fig. 6: SyS-MPGPE, n-D Rastrigin", ylabel="fraction of the maximum")
    _plot_scaling(args.out / "fig6_scaling.png", rows, growth)
    common.write_json(args.out / "summary.json", {
        "wall_s_total": common.elapsed(meta), "rows": rows, "growth_per_10x_dims": growth,
        "meta": meta})
    common.print_table(rows, title=f"{EXPERIMENT}: evaluations to reach 99.9 % of the maximum")
    fm = growth["fit_mean"]
    print(f"growth per 10x dimensions (fit of the means): "
          f"{'-' if fm is None else f'{fm:.3g}'}x (paper: about 6.5x)")
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows,
            "growth_per_10x_dims": fm}


def _plot_scaling(path, rows, growth):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(5.5, 4.2), dpi=100)
    ok = [r for r in rows if r["evals_mean"]]
    if ok:
        d = np.array([r["dims"] for r in ok], float)
        m = np.array([r["evals_mean"] for r in ok])
        lo = m - np.array([r["evals_min"] for r in ok])
        hi = np.array([r["evals_max"] for r in ok]) - m
        ax.errorbar(d, m, yerr=[lo, hi], fmt="o-", capsize=4, label="mean (min/max) over runs")
        for r, x, y in zip(ok, d, m):
            ax.annotate(r["reached"], (x, y), textcoords="offset points", xytext=(6, -12),
                        fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dimensions n")
    ax.set_ylabel("evaluations to reach 99.9 % of the maximum")
    g = growth.get("fit_mean")
    ax.set_title(f"growth per 10x n: {g:.3g}x (paper ~6.5x)" if g else "growth per 10x n: -",
                 fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
