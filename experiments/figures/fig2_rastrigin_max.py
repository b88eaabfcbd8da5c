"""Fig. 2: PGPE, MPGPE and SyS-MPGPE maximising the 200-D Rastrigin function.

Paper: alpha_mu = alpha_sigma = 0.0125, alpha_pi = 0.00625 for SyS-MPGPE and PGPE,
0.025 / 0.0125 for MPGPE; 100 runs; SyS-MPGPE reaches a global maximum in about 1.5e5
evaluations, PGPE converges to a suboptimal solution, MPGPE is slow at the start.

Writes to --out: one ``<algorithm>.{npz,csv,json}`` per algorithm, ``summary.json``,
``manifest.json`` and ``fig2.png`` (search centre and best sample so far; mean, ± std,
dashed min/max over runs).

    python -m experiments.figures.fig2_rastrigin_max            # paper size
    python -m experiments.figures.fig2_rastrigin_max --quick    # seconds
"""
from __future__ import annotations

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, runs, tables

EXPERIMENT = "fig2_rastrigin_max"
FIGURE = paper.FIGURES["fig2"]
#: the algorithms in the order of their keys (run set i uses fold_in(key, i))
ALGORITHMS = ("SysMPGPE", "PGPE", "MPGPE")


def build_parser():
    rates, mpgpe = FIGURE.rates["SysMPGPE"], FIGURE.rates["MPGPE"]
    p = cli.figure_parser(FIGURE, EXPERIMENT, __doc__, module=__spec__.name)
    cli.add_dims_option(p, FIGURE)
    p.add_argument("--algorithms", type=cli.algorithm_list(ALGORITHMS),
                   default=list(ALGORITHMS),
                   help=f"comma-separated subset of {','.join(ALGORITHMS)} (any spelling, "
                        "e.g. SyS-MPGPE or sys_mpgpe)")
    p.add_argument("--lr", type=cli.positive_float, default=rates["lr_mu"],
                   help=f"alpha_mu = alpha_sigma of PGPE and SyS-MPGPE (default {rates['lr_mu']})")
    p.add_argument("--lr-pi", type=cli.positive_float, default=rates["lr_pi"],
                   help=f"alpha_pi of SyS-MPGPE (default {rates['lr_pi']})")
    p.add_argument("--mpgpe-lr", type=cli.positive_float, default=mpgpe["lr_mu"],
                   help=f"alpha_mu = alpha_sigma of MPGPE (default {mpgpe['lr_mu']})")
    p.add_argument("--mpgpe-lr-pi", type=cli.positive_float, default=mpgpe["lr_pi"],
                   help=f"alpha_pi of MPGPE (default {mpgpe['lr_pi']})")
    cli.add_mixture_options(p)
    return p


def make_strategy(args, name: str):
    """The figure's strategy ``name`` at the step sizes and sizes of the command line."""
    n = args.dims
    if name == "PGPE":
        return FIGURE.strategy(name, num_params=n, lr_mu=args.lr, lr_sigma=args.lr)
    lr, lr_pi = (args.mpgpe_lr, args.mpgpe_lr_pi) if name == "MPGPE" else (args.lr, args.lr_pi)
    return FIGURE.strategy(name, num_params=n, num_components=args.components,
                           init_std=args.init_std, lr_mu=lr, lr_sigma=lr, lr_pi=lr_pi)


def main(argv=None) -> dict:
    args = cli.parse_args(build_parser(), argv, defaults=dict(dims=FIGURE.num_params),
                          quick=FIGURE.quick)

    import jax
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    threshold = ras.reach_threshold(n, maximize=True)
    meta = records.metadata(args, task=f"rastrigin-{n}d", goal="maximise",
                            reach_definition=f"best sample so far >= {ras.REACH_FRACTION} * "
                                             f"n * {ras.MAX_1D} = {threshold:.6g}")
    key = jax.random.PRNGKey(args.seed)
    results, rows = {}, []
    for name in args.algorithms:
        label = presets.label(name)
        res, s = runs.run_and_save(args, presets.slug(name), make_strategy(args, name),
                                   ras.rastrigin,
                                   key=jax.random.fold_in(key, ALGORITHMS.index(name)),
                                   meta=meta, maximize=True, threshold=threshold,
                                   extra={"label": label})
        results[label] = res
        rows.append(tables.summary_row(label, s, scale=ras.rastrigin_max(n)))
    plots.plot_curves(args.out / "fig2.png", results, hline=ras.rastrigin_max(n),
                      title=f"Fig. 2: maximising {n}-D Rastrigin", ylabel="Rastrigin value")
    records.write_summary(args.out, meta, rows, figure=FIGURE.name, experiment=EXPERIMENT)
    tables.print_table(rows, title=f"{EXPERIMENT} (rewards as fraction of the {n}-D maximum)")
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows}


if __name__ == "__main__":
    main()
