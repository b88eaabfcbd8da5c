"""Figs. 2-4 with the reward normalisation's m set to the *known* optimum (Sec. II-G).

The paper defines m as "the maximum reward the agent can receive, if this is known, or the
maximum reward received so far if it is not". For Rastrigin the optimum is known
(n · 40.35329 when maximising, 0 when minimising, i.e. a maximum reward of −0), while the
figure scripts use jpgpe's default, the best reward seen so far. This script reruns the
PGPE-family curves of Figs. 2, 3 and 4 with m = the known optimum, same seeds and budgets,
so the two readings of the paper can be compared side by side (the ES needs no m).

Writes to ``--out``/``fig<N>/``: one ``<algorithm>.{npz,csv,json}`` per algorithm, a
``summary.json`` and a PNG per figure.

    python experiments/known_max_variant.py                 # paper sizes
    python experiments/known_max_variant.py --quick
    python experiments/known_max_variant.py --figures 3,4
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

EXPERIMENT = "known_max_variant"
QUICK = dict(runs=4, evaluations=20_000, log_points=50, dims=20)
# figure -> (goal, algorithms with their learning rates (alpha_mu = alpha_sigma, alpha_pi))
FIGURES = {
    2: ("maximise", {"sys_mpgpe": (0.0125, 0.00625), "pgpe": (0.0125, None), "mpgpe": (0.025, 0.0125)}),
    3: ("minimise", {"sys_mpgpe": (0.2, 0.1), "pgpe": (0.2, None)}),
    4: ("maximise", {"sys_mpgpe": (0.2, 0.1), "pgpe": (0.2, None)}),
}
LABELS = {"sys_mpgpe": "SyS-MPGPE", "pgpe": "PGPE", "mpgpe": "MPGPE"}


def build_parser():
    p = common.make_parser(EXPERIMENT, __doc__, runs=100, evaluations=200_000)
    p.add_argument("--dims", type=common.positive_int, default=None,
                   help="Rastrigin dimension n (default 200; 20 with --quick)")
    p.add_argument("--figures", default="2,3,4", help="comma-separated subset of 2,3,4")
    return p


def make_strategy(name, n, lr, lr_pi, max_reward):
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    box = (-ras.BOUND, ras.BOUND)
    if name == "pgpe":
        return jpgpe.PGPE(n, box, lr_mu=lr, lr_sigma=lr, max_reward=max_reward)
    cls = jpgpe.SysMPGPE if name == "sys_mpgpe" else jpgpe.MPGPE
    return cls(n, box, lr_mu=lr, lr_sigma=lr, lr_pi=lr_pi, max_reward=max_reward)


def main(argv=None) -> dict:
    parser = build_parser()
    args = common.parse_args(parser, argv, defaults=dict(dims=200), quick=QUICK)
    try:
        figures = [int(f) for f in args.figures.split(",") if f.strip()]
    except ValueError:
        figures = []
    if not figures or any(f not in FIGURES for f in figures):
        parser.error(f"--figures must be a comma-separated subset of 2,3,4, got {args.figures!r}")

    import jax
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    out_root = args.out
    key = jax.random.PRNGKey(args.seed)
    rows_all = []
    for fig in figures:
        goal, algos = FIGURES[fig]
        maximize = goal == "maximise"
        # m in the strategy's (maximised) reward units: the optimum, negated when minimising
        known_m = ras.rastrigin_max(n) if maximize else -0.0
        args.out = out_root / f"fig{fig}"
        args.out.mkdir(parents=True, exist_ok=True)
        threshold = ras.reach_threshold(n, maximize=maximize)
        meta = common.metadata(args, task=f"rastrigin-{n}d", goal=goal, figure=fig,
                               normalisation=f"m = known optimum reward ({known_m:.6g})")
        results, rows = {}, []
        for i, (name, (lr, lr_pi)) in enumerate(algos.items()):
            strategy = make_strategy(name, n, lr, lr_pi, known_m)
            res, s = common.run_and_save(args, name, strategy, ras.rastrigin,
                                         key=jax.random.fold_in(key, i), meta=meta,
                                         maximize=maximize, threshold=threshold,
                                         extra={"label": LABELS[name]})
            label = f"{LABELS[name]} (m known)"
            results[label] = res
            rows.append(common.summary_row(label, s, scale=ras.rastrigin_max(n) if maximize else None))
        common.plot_curves(args.out / f"fig{fig}_known_max.png", results,
                           hline=ras.rastrigin_max(n) if maximize else None,
                           logy=not maximize,
                           title=f"Fig. {fig} with m = known optimum: {goal} {n}-D Rastrigin",
                           ylabel="Rastrigin value")
        common.write_json(args.out / "summary.json", {"rows": rows, "meta": meta})
        common.print_table(rows, title=f"Fig. {fig}, m = known optimum ({goal})")
        rows_all += [dict(r, figure=fig) for r in rows]
    return {"experiment": EXPERIMENT, "out": str(out_root), "rows": rows_all}


if __name__ == "__main__":
    main()
