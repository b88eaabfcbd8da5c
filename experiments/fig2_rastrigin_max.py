"""Fig. 2: PGPE, MPGPE and SyS-MPGPE maximising the 200-D Rastrigin function.

Paper: alpha_mu = alpha_sigma = 0.0125, alpha_pi = 0.00625 for SyS-MPGPE and PGPE,
0.025 / 0.0125 for MPGPE; 100 runs; SyS-MPGPE reaches a global maximum in about 1.5e5
evaluations, PGPE converges to a suboptimal solution, MPGPE is slow at the start.

Writes to --out: one ``<algorithm>.{npz,csv,json}`` per algorithm, ``summary.json`` and
``fig2.png`` (search centre and best sample so far; mean, ± std, dashed min/max over runs).

    python -m experiments.fig2_rastrigin_max            # paper size
    python -m experiments.fig2_rastrigin_max --quick    # seconds
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

EXPERIMENT = "fig2_rastrigin_max"
ALGORITHMS = ("sys_mpgpe", "pgpe", "mpgpe")
LABELS = {"sys_mpgpe": "SyS-MPGPE", "pgpe": "PGPE", "mpgpe": "MPGPE"}
QUICK = dict(runs=4, evaluations=20_000, log_points=50, dims=20)


def build_parser():
    p = common.make_parser(EXPERIMENT, __doc__, runs=100, evaluations=200_000)
    p.add_argument("--dims", type=common.positive_int, default=None,
                   help="Rastrigin dimension n (default 200; 20 with --quick)")
    p.add_argument("--algorithms", default=",".join(ALGORITHMS),
                   help=f"comma-separated subset of {','.join(ALGORITHMS)}")
    p.add_argument("--lr", type=common.positive_float, default=0.0125,
                   help="alpha_mu = alpha_sigma of PGPE and SyS-MPGPE (default 0.0125)")
    p.add_argument("--lr-pi", type=common.positive_float, default=0.00625,
                   help="alpha_pi of SyS-MPGPE (default 0.00625)")
    p.add_argument("--mpgpe-lr", type=common.positive_float, default=0.025,
                   help="alpha_mu = alpha_sigma of MPGPE (default 0.025)")
    p.add_argument("--mpgpe-lr-pi", type=common.positive_float, default=0.0125,
                   help="alpha_pi of MPGPE (default 0.0125)")
    p.add_argument("--init-std", type=common.positive_float, default=None,
                   help="initial sigma of every mixture component (default: the library's "
                        "near-uniform mixture, width / (K sqrt 2))")
    p.add_argument("--components", type=common.positive_int, default=10,
                   help="Gaussians per parameter of the mixtures (default 10)")
    return p


def parse_algorithms(parser, text):
    algos = [a.strip().lower().replace("-", "_") for a in text.split(",") if a.strip()]
    bad = [a for a in algos if a not in ALGORITHMS]
    if bad or not algos:
        parser.error(f"--algorithms: unknown {bad or text!r}; choose from {', '.join(ALGORITHMS)}")
    return algos


def main(argv=None) -> dict:
    parser = build_parser()
    args = common.parse_args(parser, argv, defaults=dict(dims=200), quick=QUICK)
    algos = parse_algorithms(parser, args.algorithms)

    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    box = (-ras.BOUND, ras.BOUND)
    strategies = {
        "sys_mpgpe": lambda: jpgpe.SysMPGPE(n, box, num_components=args.components, num_pairs=1,
                                            init_std=args.init_std,
                                            lr_mu=args.lr, lr_sigma=args.lr, lr_pi=args.lr_pi),
        "pgpe": lambda: jpgpe.PGPE(n, box, num_pairs=1, lr_mu=args.lr, lr_sigma=args.lr,
                                   sampling="symmetric"),
        "mpgpe": lambda: jpgpe.MPGPE(n, box, num_components=args.components, num_samples=1,
                                     init_std=args.init_std,
                                     lr_mu=args.mpgpe_lr, lr_sigma=args.mpgpe_lr,
                                     lr_pi=args.mpgpe_lr_pi),
    }
    threshold = ras.reach_threshold(n, maximize=True)
    meta = common.metadata(args, task=f"rastrigin-{n}d", goal="maximise",
                           reach_definition=f"best sample so far >= {ras.REACH_FRACTION} * "
                                            f"n * {ras.MAX_1D} = {threshold:.6g}")
    key = jax.random.PRNGKey(args.seed)
    results, rows, summaries = {}, [], {}
    for name in algos:
        res, s = common.run_and_save(args, name, strategies[name](), ras.rastrigin,
                                     key=jax.random.fold_in(key, ALGORITHMS.index(name)),
                                     meta=meta, maximize=True, threshold=threshold,
                                     extra={"label": LABELS[name]})
        results[LABELS[name]] = res
        summaries[name] = s
        rows.append(common.summary_row(LABELS[name], s, scale=ras.rastrigin_max(n)))
    common.plot_curves(args.out / "fig2.png", results, hline=ras.rastrigin_max(n),
                       title=f"Fig. 2: maximising {n}-D Rastrigin", ylabel="Rastrigin value")
    common.write_json(args.out / "summary.json", {
        "wall_s_total": common.elapsed(meta), "rows": rows, "meta": meta})
    common.print_table(rows, title=f"{EXPERIMENT} (rewards as fraction of the {n}-D maximum)")
    return {"experiment": EXPERIMENT, "out": str(args.out), "rows": rows}


if __name__ == "__main__":
    main()
