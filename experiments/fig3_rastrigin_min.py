"""Fig. 3: SyS-MPGPE, PGPE and ES minimising the 200-D Rastrigin function.

Paper ("standard" meta-parameters): alpha_mu = alpha_sigma = 0.2, alpha_pi = 0.1; the ES's
population chosen by a search from (6,36) to (600,3600); 100 runs. Claim: minimising,
SyS-MPGPE ~ PGPE > ES (Fig. 4, maximising: SyS-MPGPE >> ES >~ PGPE).

The ES search is its own sweep (``--search-runs`` runs per setting, other seeds than the
final runs), over the populations of ``--es-populations`` and the recombinations of
``--es-recombination``; the setting with the best mean final best-so-far is then run with
``--runs`` runs. ``--compare`` adds evosax's PGPE and SNES (``pip install jpgpe[compare]``).

Writes to --out: ``<algorithm>.{npz,csv,json}``, ``es_search/es_<mu>_<lambda>_<recomb>.*``,
``es_search.json`` (the table and the choice),
``evosax_{pgpe,snes}.*`` with --compare, ``summary.json`` and ``<fig>.png``.

    python -m experiments.fig3_rastrigin_min            # paper size
    python -m experiments.fig3_rastrigin_min --quick    # seconds
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

ES_POPULATIONS = "6:36,15:100,30:200,60:360,150:1000,300:2000,600:3600"
QUICK = dict(runs=4, evaluations=20_000, log_points=50, dims=20, search_runs=2,
             es_populations="6:36,30:200")


def population_list(text: str) -> list[tuple[int, int]]:
    """argparse type: ``mu:lambda`` pairs, comma-separated, with lambda > mu >= 1."""
    pops = []
    for item in str(text).replace(" ", "").split(","):
        if not item:
            continue
        try:
            mu, lam = (int(v) for v in item.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected mu:lambda pairs like 6:36,15:100, got {item!r}") from None
        if mu < 1 or lam <= mu:
            raise argparse.ArgumentTypeError(f"need lambda > mu >= 1, got {item!r}")
        pops.append((mu, lam))
    if not pops:
        raise argparse.ArgumentTypeError("empty --es-populations")
    return pops


def build_parser(experiment: str, doc: str):
    p = common.make_parser(experiment, doc, runs=100, evaluations=200_000)
    p.add_argument("--dims", type=common.positive_int, default=None,
                   help="Rastrigin dimension n (default 200; 20 with --quick)")
    p.add_argument("--lr", type=common.positive_float, default=0.2,
                   help="alpha_mu = alpha_sigma of PGPE and SyS-MPGPE (default 0.2)")
    p.add_argument("--lr-pi", type=common.positive_float, default=0.1,
                   help="alpha_pi of SyS-MPGPE (default 0.1)")
    p.add_argument("--init-std", type=common.positive_float, default=None,
                   help="initial sigma of every mixture component (default: the library's "
                        "near-uniform mixture, width / (K sqrt 2))")
    p.add_argument("--components", type=common.positive_int, default=10,
                   help="Gaussians per parameter of the mixture (default 10)")
    p.add_argument("--es-populations", default=None,
                   help=f"ES (mu, lambda) settings searched (default {ES_POPULATIONS})")
    p.add_argument("--es-recombination", default="none,intermediate",
                   help="ES recombinations searched: none, intermediate (default both)")
    p.add_argument("--search-runs", type=common.positive_int, default=None,
                   help="runs per ES setting in the search (default 10)")
    p.add_argument("--es", default=None, metavar="MU:LAMBDA[:RECOMB]",
                   help="skip the search and use this ES setting")
    p.add_argument("--compare", action="store_true",
                   help="also run evosax's PGPE and SNES (needs pip install jpgpe[compare])")
    p.add_argument("--compare-population", type=common.positive_int, default=100,
                   help="population of the evosax strategies (default 100)")
    p.add_argument("--compare-std-init", type=common.positive_float, default=2.5,
                   help="initial standard deviation of the evosax strategies (default 2.5)")
    return p


def _recombinations(parser, text):
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in ("none", "intermediate")]
    if bad or not items:
        parser.error(f"--es-recombination: unknown {bad or text!r}; use none, intermediate")
    return items


def _es_setting(parser, text):
    parts = text.split(":")
    recomb = parts[2] if len(parts) == 3 else "none"
    try:
        if len(parts) not in (2, 3):
            raise argparse.ArgumentTypeError(f"expected MU:LAMBDA[:RECOMB], got {text!r}")
        (mu, lam), = population_list(":".join(parts[:2]))
    except argparse.ArgumentTypeError as e:
        parser.error(f"--es: {e}")
    _recombinations(parser, recomb)
    return mu, lam, recomb


def run(argv=None, *, maximize: bool, experiment: str, doc: str, fig: str) -> dict:
    parser = build_parser(experiment, doc)
    args = common.parse_args(parser, argv, quick=QUICK,
                             defaults=dict(dims=200, search_runs=10, es_populations=ES_POPULATIONS))
    try:
        populations = population_list(args.es_populations)
    except argparse.ArgumentTypeError as e:
        parser.error(f"--es-populations: {e}")
    recombs = _recombinations(parser, args.es_recombination)
    fixed_es = _es_setting(parser, args.es) if args.es else None
    if args.compare:
        try:
            import evosax  # noqa: F401  (only with --compare)
        except ImportError:
            parser.error("--compare needs evosax: pip install jpgpe[compare]  (or pip install evosax)")

    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n = args.dims
    box = (-ras.BOUND, ras.BOUND)
    goal = "maximise" if maximize else "minimise"
    threshold = ras.reach_threshold(n, maximize=maximize)
    scale = ras.rastrigin_max(n) if maximize else None
    meta = common.metadata(args, task=f"rastrigin-{n}d", goal=goal,
                           reach_definition=f"best sample so far {'>=' if maximize else '<='} "
                                            f"{threshold:.6g} ({ras.REACH_FRACTION} of the way "
                                            f"from the worst to the best value)")
    key = jax.random.PRNGKey(args.seed)

    def better(a, b):
        return a > b if maximize else a < b

    # -- ES search: a sweep with fewer runs and other seeds than the final runs ----------
    search = []
    if fixed_es is None:
        search_dir = args.out / "es_search"
        for i, (mu, lam) in enumerate(populations):
            for j, recomb in enumerate(recombs):
                if lam > args.evaluations:
                    continue
                name = f"es_{mu}_{lam}_{recomb}"
                _, s = common.run_and_save(
                    argparse.Namespace(**{**vars(args), "out": search_dir}), name,
                    jpgpe.ES(n, box, num_parents=mu, num_offspring=lam, recombination=recomb),
                    ras.rastrigin, key=jax.random.fold_in(key, 1000 + 10 * i + j), meta=meta,
                    maximize=maximize, threshold=threshold, runs=args.search_runs)
                search.append({"mu": mu, "lambda": lam, "recombination": recomb,
                               "runs": s["runs"],
                               "final_best_mean": s["final_best_so_far"]["mean"],
                               "final_best_std": s["final_best_so_far"]["std"],
                               "final_center_mean": s["final_center_reward"]["mean"]})
        if not search:
            parser.error("no ES setting fits the budget (lambda > --evaluations)")
        chosen = search[0]
        for row in search[1:]:
            if better(row["final_best_mean"], chosen["final_best_mean"]):
                chosen = row
        es_choice = (chosen["mu"], chosen["lambda"], chosen["recombination"])
        common.print_table(search, title=f"ES search ({args.search_runs} runs each, {goal})")
        print(f"chosen ES: ({es_choice[0]},{es_choice[1]}) recombination={es_choice[2]}")
        common.write_json(args.out / "es_search.json",
                          {"rows": search, "chosen": chosen, "criterion":
                           f"{'highest' if maximize else 'lowest'} mean final best-so-far",
                           "meta": meta})
    else:
        es_choice = fixed_es

    # -- final runs ---------------------------------------------------------------------
    mu, lam, recomb = es_choice
    es_label = f"ES ({mu},{lam})" + ("" if recomb == "none" else f" {recomb}")
    algos = {
        "sys_mpgpe": ("SyS-MPGPE", jpgpe.SysMPGPE(n, box, num_components=args.components,
                                                  init_std=args.init_std,
                                                  num_pairs=1, lr_mu=args.lr,
                                                  lr_sigma=args.lr, lr_pi=args.lr_pi)),
        "pgpe": ("PGPE", jpgpe.PGPE(n, box, num_pairs=1, lr_mu=args.lr, lr_sigma=args.lr,
                                    sampling="symmetric")),
        "es": (es_label, jpgpe.ES(n, box, num_parents=mu, num_offspring=lam,
                                  recombination=recomb)),
    }
    results, rows = {}, []
    for i, (name, (label, strategy)) in enumerate(algos.items()):
        res, s = common.run_and_save(args, name, strategy, ras.rastrigin,
                                     key=jax.random.fold_in(key, i), meta=meta,
                                     maximize=maximize, threshold=threshold,
                                     extra={"label": label})
        results[label] = res
        rows.append(common.summary_row(label, s, scale=scale))
    if args.compare:
        from experiments import fig3_evosax_compare as evosax_compare
        for i, which in enumerate(("PGPE", "SNES")):
            label = f"evosax {which}"
            t0 = time.perf_counter()
            curves, info = evosax_compare.run(which, n, ras.rastrigin, jax.random.fold_in(key, 50 + i),
                                              runs=args.runs, evaluations=args.evaluations,
                                              population=args.compare_population,
                                              maximize=maximize, log_points=args.log_points,
                                              box=box, std_init=args.compare_std_init)
            s = common.save_run(args.out, f"evosax_{which.lower()}", curves, meta,
                                threshold=threshold, maximize=maximize,
                                extra={"label": label, **info,
                                       "wall_s": round(time.perf_counter() - t0, 3)})
            results[label] = curves
            rows.append(common.summary_row(label, s, scale=scale))

    common.plot_curves(args.out / f"{fig}.png", results,
                       hline=ras.rastrigin_max(n) if maximize else None, logy=not maximize,
                       title=f"{fig.replace('fig', 'Fig. ')}: {goal} {n}-D Rastrigin",
                       ylabel="Rastrigin value")
    common.write_json(args.out / "summary.json", {
        "wall_s_total": common.elapsed(meta), "rows": rows, "es_choice": list(es_choice),
        "es_search": search, "meta": meta})
    unit = f"as fraction of the {n}-D maximum" if maximize else "raw values, lower is better"
    common.print_table(rows, title=f"{experiment} ({unit})")
    return {"experiment": experiment, "out": str(args.out), "rows": rows,
            "es_choice": f"({mu},{lam}) {recomb}"}


EXPERIMENT = "fig3_rastrigin_min"


def main(argv=None) -> dict:
    return run(argv, maximize=False, experiment=EXPERIMENT, doc=__doc__, fig="fig3")


if __name__ == "__main__":
    main()
