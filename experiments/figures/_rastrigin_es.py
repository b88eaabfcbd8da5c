"""What Figs. 3 and 4 share: SyS-MPGPE, PGPE and a searched (mu, lambda)-ES on Rastrigin.

Fig. 3 minimises, Fig. 4 maximises; both use the paper's "standard" meta-parameters and
choose the ES's population by a search: its own sweep (``--search-runs`` runs per setting,
other seeds than the final runs) over the populations of ``--es-populations`` and the
recombinations of ``--es-recombination``; the setting with the best mean final
best-so-far is then run with ``--runs`` runs. ``--compare`` adds evosax's PGPE and SNES
(``pip install jpgpe[compare]``).

Files in --out: ``<algorithm>.{npz,csv,json}``, ``es_search/es_<mu>_<lambda>_<recomb>.*``,
``es_search.json`` (the table and the choice), ``evosax_{pgpe,snes}.*`` with --compare,
``summary.json``, ``manifest.json`` and ``<fig>.png``.

Keys: ES search setting (i, j) (population i, recombination j) uses
``fold_in(key, 1000 + 10 i + j)``, final run set i (SyS-MPGPE, PGPE, ES) ``fold_in(key, i)``,
the evosax strategies ``fold_in(key, 50 + i)``.

With ``--workers N`` the search's run sets and the final SyS-MPGPE and PGPE run sets run
N at a time in threads (the final ES once chosen): each is the ``jpgpe.optimize`` call it
would be alone, so its result is the same; their XLA compilations, most of a run set's
time on a GPU at these sizes, overlap (a run set's ``wall_s`` then includes the time it
shared the cores and the device with the others).
"""
from __future__ import annotations

import argparse
import contextlib
import time
from concurrent.futures import Future, ThreadPoolExecutor

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, runs, tables

#: the final run sets, in the order of their keys
FINAL = ("SysMPGPE", "PGPE", "ES")
EVOSAX = ("PGPE", "SNES")


# --------------------------------------------------------------------------- command line


def population_list(value) -> list[tuple[int, int]]:
    """``mu:lambda`` pairs (comma-separated text or a sequence of pairs), lambda > mu >= 1."""
    items = str(value).replace(" ", "").split(",") if isinstance(value, str) else list(value)
    pops = []
    for item in items:
        if not item:
            continue
        try:
            mu, lam = (int(v) for v in (item.split(":") if isinstance(item, str) else item))
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"expected mu:lambda pairs like 6:36,15:100, got {item!r}") from None
        if mu < 1 or lam <= mu:
            raise argparse.ArgumentTypeError(f"need lambda > mu >= 1, got {item!r}")
        pops.append((mu, lam))
    if not pops:
        raise argparse.ArgumentTypeError("empty --es-populations")
    return pops


def _recombinations(parser, value) -> list[str]:
    items = ([t.strip() for t in value.split(",") if t.strip()] if isinstance(value, str)
             else list(value))
    bad = [t for t in items if t not in paper.ES_RECOMBINATIONS]
    if bad or not items:
        parser.error(f"--es-recombination: unknown {bad or value!r}; use "
                     f"{', '.join(paper.ES_RECOMBINATIONS)}")
    return items


def _es_setting(parser, text) -> tuple[int, int, str]:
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


def _text(pops) -> str:
    return ",".join(f"{mu}:{lam}" for mu, lam in pops)


def build_parser(figure: paper.Figure, experiment: str, doc: str, module: str):
    rates = figure.rates["SysMPGPE"]
    p = cli.figure_parser(figure, experiment, doc, module=module)
    cli.add_dims_option(p, figure)
    p.add_argument("--lr", type=cli.positive_float, default=rates["lr_mu"],
                   help=f"alpha_mu = alpha_sigma of PGPE and SyS-MPGPE (default {rates['lr_mu']})")
    p.add_argument("--lr-pi", type=cli.positive_float, default=rates["lr_pi"],
                   help=f"alpha_pi of SyS-MPGPE (default {rates['lr_pi']})")
    cli.add_mixture_options(p)
    p.add_argument("--es-populations", default=None,
                   help=f"ES (mu, lambda) settings searched (default "
                        f"{_text(figure.options['es_populations'])})")
    p.add_argument("--es-recombination", default=None,
                   help=f"ES recombinations searched: {', '.join(paper.ES_RECOMBINATIONS)} "
                        "(default all)")
    p.add_argument("--search-runs", type=cli.positive_int, default=None,
                   help=f"runs per ES setting in the search "
                        f"(default {figure.options['search_runs']})")
    p.add_argument("--es", default=None, metavar="MU:LAMBDA[:RECOMB]",
                   help="skip the search and use this ES setting")
    # default 1: beside the other figures of the full reproduction the threads slowed the
    # whole (docs/PERFORMANCE.md)
    p.add_argument("--workers", type=cli.positive_int, default=1,
                   help="run sets run at once, in threads (default 1: one after another); "
                        "results are the same")
    p.add_argument("--compare", action="store_true",
                   help="also run evosax's PGPE and SNES (needs pip install jpgpe[compare])")
    p.add_argument("--compare-population", type=cli.positive_int, default=100,
                   help="population of the evosax strategies (default 100)")
    p.add_argument("--compare-std-init", type=cli.positive_float, default=2.5,
                   help="initial standard deviation of the evosax strategies (default 2.5)")
    return p


def parse(figure: paper.Figure, experiment: str, doc: str, module: str, argv):
    """The parsed command line, with ``populations``, ``recombinations`` and ``fixed_es``."""
    parser = build_parser(figure, experiment, doc, module)
    args = cli.parse_args(parser, argv, quick=figure.quick,
                          defaults=dict(dims=figure.num_params, **figure.options))
    try:
        args.populations = population_list(args.es_populations)
    except argparse.ArgumentTypeError as e:
        parser.error(f"--es-populations: {e}")
    args.recombinations = _recombinations(parser, args.es_recombination)
    args.fixed_es = _es_setting(parser, args.es) if args.es else None
    if args.compare:
        try:
            import evosax  # noqa: F401  (only with --compare)
        except ImportError:
            parser.error("--compare needs evosax: pip install jpgpe[compare]  "
                         "(or pip install evosax)")
    if args.fixed_es is None and all(lam > args.evaluations for _, lam in args.populations):
        parser.error("no ES setting fits the budget (lambda > --evaluations)")
    return args


# --------------------------------------------------------------------------- running


class RunSets:
    """Run sets submitted to a pool of ``workers`` threads, each one ``runs.run_and_save``.

    Every run set is the call the figure makes alone (same strategy, key and sizes, so the
    same compiled program and the same result); running several at once overlaps their XLA
    compilations with each other and with the device. With more than one worker the sets
    show no progress bars (their bars would interleave): each prints one line when done.
    """

    def __init__(self, args, figure, ctx, pool: ThreadPoolExecutor | None):
        self.args, self.figure, self.ctx, self.pool = args, figure, ctx, pool

    def submit(self, out, name: str, strategy, key_index: int, **kwargs) -> Future:
        args = argparse.Namespace(**{**vars(self.args), "out": out})
        if self.pool is None:
            done = Future()
            done.set_result(self._run(args, name, strategy, key_index, kwargs))
            return done
        args.no_progress = True
        return self.pool.submit(self._run, args, name, strategy, key_index, kwargs,
                                cli.progress_enabled(self.args))

    def _run(self, args, name, strategy, key_index, kwargs, announce=False):
        ctx = self.ctx
        res, s = runs.run_and_save(args, name, strategy, ctx["fitness"],
                                   key=ctx["fold"](key_index), meta=ctx["meta"],
                                   maximize=self.figure.maximize, threshold=ctx["threshold"],
                                   **kwargs)
        if announce:
            print(f"[{args.experiment}] {name} done ({s['wall_s']:.1f} s)", flush=True)
        return res, s


def search_settings(args, figure) -> list[tuple[int, int, int, str, object]]:
    """``(key index, mu, lambda, recombination, strategy)`` of every ES search setting that
    fits the budget, in the table's order."""
    settings = []
    for i, (mu, lam) in enumerate(args.populations):
        for j, recomb in enumerate(args.recombinations):
            if lam <= args.evaluations:
                settings.append((1000 + 10 * i + j, mu, lam, recomb, figure.strategy(
                    "ES", num_params=args.dims, num_parents=mu, num_offspring=lam,
                    recombination=recomb)))
    return settings


def submit_search(sets: RunSets) -> list[tuple[tuple, Future]]:
    """Start the ES search: one run set per setting; ``[(setting, future)]``."""
    args = sets.args
    return [((mu, lam, recomb), sets.submit(args.out / "es_search", f"es_{mu}_{lam}_{recomb}",
                                            es, k, runs=args.search_runs))
            for k, mu, lam, recomb, es in search_settings(args, sets.figure)]


def es_search(args, figure, ctx, submitted) -> tuple[list[dict], tuple[int, int, str]]:
    """The ES search's rows (from :func:`submit_search`'s run sets) and the choice."""
    search = []
    for (mu, lam, recomb), future in submitted:
        s = future.result()[1]
        search.append({"mu": mu, "lambda": lam, "recombination": recomb,
                       "runs": s["runs"],
                       "final_best_mean": s["final_best_so_far"]["mean"],
                       "final_best_std": s["final_best_so_far"]["std"],
                       "final_center_mean": s["final_center_reward"]["mean"]})
    chosen = search[0]
    for row in search[1:]:
        a, b = row["final_best_mean"], chosen["final_best_mean"]
        if (a > b) if figure.maximize else (a < b):
            chosen = row
    goal = "maximise" if figure.maximize else "minimise"
    tables.print_table(search, title=f"ES search ({args.search_runs} runs each, {goal})")
    print(f"chosen ES: ({chosen['mu']},{chosen['lambda']}) "
          f"recombination={chosen['recombination']}")
    records.write_json(args.out / "es_search.json",
                       {"rows": search, "chosen": chosen, "criterion":
                        f"{'highest' if figure.maximize else 'lowest'} mean final best-so-far",
                        "meta": ctx["meta"]})
    return search, (chosen["mu"], chosen["lambda"], chosen["recombination"])


def final_strategies(args, figure, es_choice=None) -> dict[str, tuple[str, object]]:
    """Algorithm -> (plot label, strategy) of the final run sets, in :data:`FINAL` order
    (without the ES where ``es_choice`` is None)."""
    n, lr = args.dims, args.lr
    final = {
        "SysMPGPE": (presets.label("SysMPGPE"), figure.strategy(
            "SysMPGPE", num_params=n, num_components=args.components, init_std=args.init_std,
            lr_mu=lr, lr_sigma=lr, lr_pi=args.lr_pi)),
        "PGPE": (presets.label("PGPE"), figure.strategy("PGPE", num_params=n, lr_mu=lr,
                                                        lr_sigma=lr)),
    }
    if es_choice is not None:
        mu, lam, recomb = es_choice
        final["ES"] = (f"ES ({mu},{lam})" + ("" if recomb == "none" else f" {recomb}"),
                       figure.strategy("ES", num_params=n, num_parents=mu, num_offspring=lam,
                                       recombination=recomb))
    return final


def submit_final(sets: RunSets, final: dict) -> dict[str, tuple[str, Future]]:
    """Start the final run sets (key ``fold_in(key, i)``, i their place in :data:`FINAL`)."""
    return {name: (label, sets.submit(sets.args.out, presets.slug(name), strategy,
                                      FINAL.index(name), extra={"label": label}))
            for name, (label, strategy) in final.items()}


def compare_runs(args, figure, ctx, results: dict, rows: list) -> None:
    """evosax's PGPE and SNES (``--compare``): saved like the others, added to the plot."""
    from experiments.figures import _evosax

    for i, which in enumerate(EVOSAX):
        label = f"evosax {which}"
        t0 = time.perf_counter()
        curves, info = _evosax.run(which, args.dims, ctx["fitness"], ctx["fold"](50 + i),
                                   runs=args.runs, evaluations=args.evaluations,
                                   population=args.compare_population,
                                   maximize=figure.maximize, log_points=args.log_points,
                                   box=figure.interval, std_init=args.compare_std_init)
        s = runs.save_run(args.out, f"evosax_{which.lower()}", curves, ctx["meta"],
                          threshold=ctx["threshold"], maximize=figure.maximize,
                          extra={"label": label, **info,
                                 "wall_s": round(time.perf_counter() - t0, 3)})
        results[label] = curves
        rows.append(tables.summary_row(label, s, scale=ctx["scale"]))


def _context(args, figure) -> dict:
    """What every run set needs: fitness, threshold, the maximum (None when minimising),
    metadata, and ``fold(i)``, the figure's key folded with ``i``."""
    import jax
    from jpgpe.tasks import rastrigin as ras

    n, maximize = args.dims, figure.maximize
    threshold = ras.reach_threshold(n, maximize=maximize)
    meta = records.metadata(
        args, task=f"rastrigin-{n}d", goal="maximise" if maximize else "minimise",
        reach_definition=f"best sample so far {'>=' if maximize else '<='} {threshold:.6g} "
                         f"({ras.REACH_FRACTION} of the way from the worst to the best value)")
    key = jax.random.PRNGKey(args.seed)
    return {"fitness": ras.rastrigin, "threshold": threshold, "meta": meta,
            "scale": ras.rastrigin_max(n) if maximize else None,  # rewards as fractions of it
            "fold": lambda i: jax.random.fold_in(key, i)}


@contextlib.contextmanager
def thread_pool(count: int):
    """A pool of ``count`` threads (None for one: run sets run where submitted); on an error
    the run sets not yet started are dropped."""
    if count == 1:
        yield None
        return
    pool = ThreadPoolExecutor(count)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_all(args, figure, ctx) -> tuple[list, tuple, dict, list]:
    """The search and the final run sets: ``(search rows, ES choice, curves by label,
    summary rows)``. The search's run sets and the final SyS-MPGPE and PGPE run sets (which
    need no choice) start at once, the final ES once the search has chosen it."""
    with thread_pool(args.workers) as pool:
        sets = RunSets(args, figure, ctx, pool)
        searching = [] if args.fixed_es else submit_search(sets)
        started = submit_final(sets, final_strategies(args, figure))
        search, es_choice = (([], args.fixed_es) if args.fixed_es
                             else es_search(args, figure, ctx, searching))
        started.update(submit_final(sets, {"ES": final_strategies(args, figure,
                                                                  es_choice)["ES"]}))
        results, rows = {}, []
        for label, future in started.values():
            res, s = future.result()
            results[label] = res
            rows.append(tables.summary_row(label, s, scale=ctx["scale"]))
    return search, es_choice, results, rows


def run(argv=None, *, figure: paper.Figure, experiment: str, doc: str, module: str) -> dict:
    """One of the two figures, end to end (see the module docstring); returns its rows."""
    args = parse(figure, experiment, doc, module, argv)
    ctx = _context(args, figure)
    search, es_choice, results, rows = run_all(args, figure, ctx)
    if args.compare:
        compare_runs(args, figure, ctx, results, rows)
    goal = "maximise" if figure.maximize else "minimise"
    title = f"{figure.name.replace('fig', 'Fig. ')}: {goal} {args.dims}-D Rastrigin"
    plots.plot_curves(args.out / f"{figure.name}.png", results, hline=ctx["scale"],
                      logy=not figure.maximize, title=title, ylabel="Rastrigin value")
    records.write_summary(args.out, ctx["meta"], rows, figure=figure.name,
                          experiment=experiment, es_choice=list(es_choice), es_search=search)
    unit = (f"as fraction of the {args.dims}-D maximum" if figure.maximize
            else "raw values, lower is better")
    tables.print_table(rows, title=f"{experiment} ({unit})")
    mu, lam, recomb = es_choice
    return {"experiment": experiment, "out": str(args.out), "rows": rows,
            "es_choice": f"({mu},{lam}) {recomb}"}
