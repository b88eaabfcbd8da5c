"""Fig. 5: SyS-MPGPE maximising the 200-D Rastrigin function with different meta-parameters.

Paper: "its ability to find an optimum appears robust to parameter choice, [but] the time
taken to converge can vary substantially" (the settings plotted are not listed in the text).
Here: the grid alpha_mu = alpha_sigma in --lr times alpha_pi in --lr-pi, every setting with
--runs runs, all of it ONE ``jpgpe.optimize`` call with per-run hyperparameters.

Writes to --out: ``grid.{npz,csv,json}`` (all runs), ``lr<a>_pi<b>.{npz,csv,json}`` per
setting, ``summary.json``, ``manifest.json`` and ``fig5.png`` (one curve per setting).

    python -m experiments.figures.fig5_meta_params                  # paper-size grid
    python -m experiments.figures.fig5_meta_params --quick          # seconds
"""
from __future__ import annotations

import numpy as np

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, runs, tables

EXPERIMENT = "fig5_meta_params"
FIGURE = paper.FIGURES["fig5"]


def _csv(values) -> str:
    return ",".join(f"{v:g}" for v in values)


def build_parser():
    p = cli.figure_parser(FIGURE, EXPERIMENT, __doc__, module=__spec__.name)
    cli.add_dims_option(p, FIGURE)
    p.add_argument("--lr", default=None,
                   help=f"alpha_mu = alpha_sigma values, comma-separated "
                        f"(default {_csv(paper.FIG5_LRS)})")
    p.add_argument("--lr-pi", default=None,
                   help="alpha_pi values, comma-separated; relative to alpha_mu (alpha_pi = "
                        "value * alpha_mu) unless --pi-absolute (default "
                        f"{_csv(paper.FIG5_PI_RATIOS)}, the paper's ratio)")
    p.add_argument("--pi-absolute", action="store_true",
                   help="--lr-pi values are absolute step sizes")
    cli.add_mixture_options(p, init_std=False)
    return p


def _tag(x: float) -> str:
    return f"{x:g}".replace(".", "p").replace("-", "m")


def settings_of(args, parser) -> list[tuple[float, float]]:
    """The grid's (alpha_mu = alpha_sigma, alpha_pi) settings, duplicates dropped, in order."""
    try:
        lrs, pis = cli.float_list(args.lr), cli.float_list(args.lr_pi)
    except Exception as e:  # argparse.ArgumentTypeError
        parser.error(f"--lr / --lr-pi: {e}")
    settings = [(lr, p if args.pi_absolute else p * lr) for lr in lrs for p in pis]
    return list(dict.fromkeys(settings))


def save_settings(args, res, settings, meta, threshold, scale):
    """One run-set file per setting (its slice of the grid); the curves and table rows."""
    curves, rows = {}, []
    for i, (a, b) in enumerate(settings):
        part = runs.select_runs(res, slice(i * args.runs, (i + 1) * args.runs))
        label = f"lr {a:g}, lr_pi {b:g}"
        s = runs.save_run(args.out, f"lr{_tag(a)}_pi{_tag(b)}", part, meta,
                          threshold=threshold, maximize=True,
                          extra={"label": label, "lr_mu": a, "lr_sigma": a, "lr_pi": b})
        curves[label] = part
        row = tables.summary_row(label, s, scale=scale)
        rows.append({"lr_mu=lr_sigma": a, "lr_pi": b,
                     **{k: v for k, v in row.items() if k != "algorithm"}})
    return curves, rows


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, quick=FIGURE.quick,
                          defaults=dict(dims=FIGURE.num_params, **FIGURE.options))
    settings = settings_of(args, parser)

    import jax
    import jax.numpy as jnp
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    lr_mu = np.repeat([s[0] for s in settings], args.runs)
    lr_pi = np.repeat([s[1] for s in settings], args.runs)
    # the step sizes are per-run hyperparameters: the constructor's are replaced
    strategy = paper.build("SysMPGPE", n, FIGURE.interval, num_components=args.components)
    hp = strategy.default_hyperparams()._replace(
        lr_mu=jnp.asarray(lr_mu), lr_sigma=jnp.asarray(lr_mu), lr_pi=jnp.asarray(lr_pi))
    threshold = ras.reach_threshold(n, maximize=True)
    meta = records.metadata(args, task=f"rastrigin-{n}d", goal="maximise",
                            settings=[{"lr_mu": a, "lr_sigma": a, "lr_pi": b}
                                      for a, b in settings],
                            reach_definition=f"best sample so far >= {threshold:.6g}")
    res, _ = runs.run_and_save(args, "grid", strategy, ras.rastrigin,
                               key=jax.random.PRNGKey(args.seed), meta=meta, maximize=True,
                               threshold=threshold, hyperparams=hp,
                               runs=args.runs * len(settings),
                               extra={"lr_mu": lr_mu.tolist(), "lr_pi": lr_pi.tolist()})
    curves, rows = save_settings(args, res, settings, meta, threshold, ras.rastrigin_max(n))
    plots.plot_curves(args.out / "fig5.png", curves, hline=ras.rastrigin_max(n), minmax=False,
                      title=f"Fig. 5: {presets.label('SysMPGPE')}, {n}-D",
                      ylabel="Rastrigin value")
    records.write_summary(args.out, meta, rows, figure=FIGURE.name, experiment=EXPERIMENT)
    tables.print_table(rows, title=f"{EXPERIMENT} (rewards as fraction of the {n}-D maximum)")
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows}


if __name__ == "__main__":
    main()
