"""Fig. 5: SyS-MPGPE maximising the 200-D Rastrigin function with different meta-parameters.

Paper: "its ability to find an optimum appears robust to parameter choice, [but] the time
taken to converge can vary substantially" (the settings plotted are not listed in the text).
Here: the grid alpha_mu = alpha_sigma in --lr times alpha_pi in --lr-pi, every setting with
--runs runs, all of it ONE ``jpgpe.optimize`` call with per-run hyperparameters.

Writes to --out: ``grid.{npz,csv,json}`` (all runs), ``lr<a>_pi<b>.{npz,csv,json}`` per
setting, ``summary.json`` and ``fig5.png`` (one curve per setting).

    python -m experiments.fig5_meta_params                  # paper-size grid
    python -m experiments.fig5_meta_params --quick          # seconds
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

EXPERIMENT = "fig5_meta_params"
LRS = "0.00625,0.0125,0.025,0.05,0.1,0.2"
LR_PIS = "0.5,1"  # multiples of alpha_mu unless --pi-absolute
QUICK = dict(runs=3, evaluations=20_000, log_points=50, dims=20, lr="0.0125,0.05,0.2",
             lr_pi="0.5")


def build_parser():
    p = common.make_parser(EXPERIMENT, __doc__, runs=100, evaluations=200_000)
    p.add_argument("--dims", type=common.positive_int, default=None,
                   help="Rastrigin dimension n (default 200; 20 with --quick)")
    p.add_argument("--lr", default=None,
                   help=f"alpha_mu = alpha_sigma values, comma-separated (default {LRS})")
    p.add_argument("--lr-pi", default=None,
                   help="alpha_pi values, comma-separated; relative to alpha_mu (alpha_pi = "
                        f"value * alpha_mu) unless --pi-absolute (default {LR_PIS}, the paper's "
                        "ratio)")
    p.add_argument("--pi-absolute", action="store_true",
                   help="--lr-pi values are absolute step sizes")
    p.add_argument("--components", type=common.positive_int, default=10,
                   help="Gaussians per parameter (default 10)")
    return p


def _tag(x: float) -> str:
    return f"{x:g}".replace(".", "p").replace("-", "m")


def main(argv=None) -> dict:
    parser = build_parser()
    args = common.parse_args(parser, argv, quick=QUICK,
                             defaults=dict(dims=200, lr=LRS, lr_pi=LR_PIS))
    try:
        lrs, pis = common.float_list(args.lr), common.float_list(args.lr_pi)
    except Exception as e:  # argparse.ArgumentTypeError
        parser.error(f"--lr / --lr-pi: {e}")

    import jax
    import jax.numpy as jnp
    import numpy as np
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    settings = []
    for lr in lrs:
        for p in pis:
            settings.append((lr, p if args.pi_absolute else p * lr))
    settings = list(dict.fromkeys(settings))  # drop duplicates, keep order
    runs_per = args.runs
    total_runs = runs_per * len(settings)
    lr_mu = np.repeat([s[0] for s in settings], runs_per)
    lr_pi = np.repeat([s[1] for s in settings], runs_per)

    strategy = jpgpe.SysMPGPE(n, (-ras.BOUND, ras.BOUND), num_components=args.components,
                              num_pairs=1)
    hp = strategy.default_hyperparams()._replace(
        lr_mu=jnp.asarray(lr_mu), lr_sigma=jnp.asarray(lr_mu), lr_pi=jnp.asarray(lr_pi))
    threshold = ras.reach_threshold(n, maximize=True)
    meta = common.metadata(args, task=f"rastrigin-{n}d", goal="maximise",
                           settings=[{"lr_mu": a, "lr_sigma": a, "lr_pi": b} for a, b in settings],
                           reach_definition=f"best sample so far >= {threshold:.6g}")
    res, _ = common.run_and_save(args, "grid", strategy, ras.rastrigin,
                                 key=jax.random.PRNGKey(args.seed), meta=meta, maximize=True,
                                 threshold=threshold, hyperparams=hp, runs=total_runs,
                                 extra={"lr_mu": lr_mu.tolist(), "lr_pi": lr_pi.tolist()})
    curves, rows = {}, []
    for i, (a, b) in enumerate(settings):
        part = common.select_runs(res, slice(i * runs_per, (i + 1) * runs_per))
        label = f"lr {a:g}, lr_pi {b:g}"
        s = common.save_run(args.out, f"lr{_tag(a)}_pi{_tag(b)}", part, meta,
                            threshold=threshold, maximize=True,
                            extra={"label": label, "lr_mu": a, "lr_sigma": a, "lr_pi": b})
        curves[label] = part
        row = common.summary_row(label, s, scale=ras.rastrigin_max(n))
        row = {"lr_mu=lr_sigma": a, "lr_pi": b, **{k: v for k, v in row.items() if k != "algorithm"}}
        rows.append(row)
    common.plot_curves(args.out / "fig5.png", curves, hline=ras.rastrigin_max(n), minmax=False,
                       title=f"Fig. 5: SyS-MPGPE, {n}-D",
                       ylabel="Rastrigin value")
    common.write_json(args.out / "summary.json", {
        "wall_s_total": common.elapsed(meta), "rows": rows, "meta": meta})
    common.print_table(rows, title=f"{EXPERIMENT} (rewards as fraction of the {n}-D maximum)")
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows}


if __name__ == "__main__":
    main()
