"""Figs. 2-4 with the reward normalisation's m set to the *known* optimum (Sec. II-G).

The paper defines m as "the maximum reward the agent can receive, if this is known, or the
maximum reward received so far if it is not". For Rastrigin the optimum is known
(n · 40.35329 when maximising, 0 when minimising, i.e. a maximum reward of −0), while the
figures use jpgpe's default, the best reward seen so far. This study reruns the
PGPE-family curves of Figs. 2, 3 and 4 with m = the known optimum, same seeds, budgets and
step sizes (``experiments.paper.FIGURES``), so the two readings of the paper can be compared
side by side (the ES needs no m).

Writes to ``--out``/``fig<N>/``: one ``<algorithm>.{npz,csv,json}`` per algorithm, a
``summary.json`` and a PNG per figure.

    python -m experiments.studies.known_max_variant                 # paper sizes
    python -m experiments.studies.known_max_variant --quick
    python -m experiments.studies.known_max_variant --figures 3,4
"""
from __future__ import annotations

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, runs, tables

EXPERIMENT = "known_max_variant"
#: figure number -> its algorithms, in the order of their keys (run set i: fold_in(key, i))
ALGORITHMS = {2: ("SysMPGPE", "PGPE", "MPGPE"), 3: ("SysMPGPE", "PGPE"),
              4: ("SysMPGPE", "PGPE")}
SIZES = paper.FIGURES["fig2"]  # Figs. 2-4 share n, runs and budget


def build_parser():
    p = cli.figure_parser(SIZES, EXPERIMENT, __doc__, module=__spec__.name)
    cli.add_dims_option(p, SIZES)
    p.add_argument("--figures", default="2,3,4", help="comma-separated subset of 2,3,4")
    return p


def run_figure(args, number: int, key) -> list[dict]:
    """One figure's run sets with m = the known optimum: its table rows."""
    import jax
    from jpgpe.tasks import rastrigin as ras

    fig = paper.FIGURES[f"fig{number}"]
    n, maximize = args.dims, fig.maximize
    goal = "maximise" if maximize else "minimise"
    # m in the strategy's (maximised) reward units: the optimum, negated when minimising
    known_m = ras.rastrigin_max(n) if maximize else -0.0
    threshold = ras.reach_threshold(n, maximize=maximize)
    meta = records.metadata(args, task=f"rastrigin-{n}d", goal=goal, figure=number,
                            normalisation=f"m = known optimum reward ({known_m:.6g})")
    results, rows = {}, []
    for i, name in enumerate(ALGORITHMS[number]):
        strategy = fig.strategy(name, num_params=n, max_reward=known_m)
        res, s = runs.run_and_save(args, presets.slug(name), strategy, ras.rastrigin,
                                   key=jax.random.fold_in(key, i), meta=meta,
                                   maximize=maximize, threshold=threshold,
                                   extra={"label": presets.label(name)})
        label = f"{presets.label(name)} (m known)"
        results[label] = res
        rows.append(tables.summary_row(label, s,
                                       scale=ras.rastrigin_max(n) if maximize else None))
    plots.plot_curves(args.out / f"fig{number}_known_max.png", results,
                      hline=ras.rastrigin_max(n) if maximize else None, logy=not maximize,
                      title=f"Fig. {number} with m = known optimum: {goal} {n}-D Rastrigin",
                      ylabel="Rastrigin value")
    records.write_json(args.out / "summary.json", {"rows": rows, "meta": meta})
    tables.print_table(rows, title=f"Fig. {number}, m = known optimum ({goal})")
    return [dict(r, figure=number) for r in rows]


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(dims=SIZES.num_params),
                          quick=SIZES.quick)
    try:
        figures = [int(f) for f in args.figures.split(",") if f.strip()]
    except ValueError:
        figures = []
    if not figures or any(f not in ALGORITHMS for f in figures):
        parser.error(f"--figures must be a comma-separated subset of 2,3,4, got {args.figures!r}")

    import jax

    out_root = args.out
    key = jax.random.PRNGKey(args.seed)
    rows_all = []
    for number in figures:
        args.out = out_root / f"fig{number}"
        args.out.mkdir(parents=True, exist_ok=True)
        rows_all += run_figure(args, number, key)
    return {"experiment": EXPERIMENT, "out": str(out_root), "rows": rows_all}


if __name__ == "__main__":
    main()
