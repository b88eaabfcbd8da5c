"""Many pairs per update must not hurt (issue 14, item 4): pair rules x pairs on Fig. 7's task.

Design, outcomes and analysis: docs/lab-notes/MANY_PAIRS_PREREGISTRATION.md. On the Fig. 7
map's PyBrain variant (index 14), PGPE and SyS-MPGPE with K = 5 and 10 at the paper's Fig. 7
step sizes run with P pairs per update, P in {1, 10, 100, 1000}, at equal evaluations, for
every many-pair rule of :data:`jpgpe.mixture_pgpe.PAIR_RULES` (``pair_rule``: mean = today,
sum, sqrt, sequential). At P = 1 every rule is the same update, so P = 1 runs once. Run r
of (variant, algorithm) has the Fig. 7 map's key for every P and rule, so P = 1 repeats the
map's runs 0..R-1 bit for bit. One compiled loop per P holds every (algorithm, rule) group
(:func:`experiments.studies.fig7_map_run.run_groups`).

Writes to --out: ``runs.npz`` (per run: P, rule, algorithm, final centre, its return and
final angle, best sample, curves), ``cells.csv``, ``summary.json`` (cells, the registered
verdicts, timings per P), ``pairs.png``, ``manifest.json``.

    python -m experiments.studies.many_pairs --runs 10                  # the CPU study
    python -m experiments.studies.many_pairs --analyse results/fig7_map/many_pairs_cpu
    python -m experiments.studies.many_pairs --quick
"""
from __future__ import annotations

import time

import numpy as np

from jpgpe.mixture_pgpe import PAIR_RULES

from experiments import paper
from experiments.lib import cli, records
from experiments.studies import fig7_map, many_pairs_report as report

EXPERIMENT = "fig7_map/many_pairs"
#: (algorithm, K) of the study: indices into fig7_map.ALGORITHMS keep the map's keys
ALGORITHMS = (("PGPE", 1), ("SysMPGPE", 5), ("SysMPGPE", 10))
PAIRS = (1, 10, 100, 1000)
RULES = tuple(PAIR_RULES)  # mean, sum, sqrt, sequential


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=10,
                        evaluations=100_000, log_points=10)
    p.add_argument("--variants", default="pybrain",
                   help="'pybrain' (the map's variant 14, default) or a comma list of indices")
    p.add_argument("--pairs", type=cli.int_list, default=None,
                   help="pairs per update (default 1,10,100,1000)")
    p.add_argument("--rules", default=",".join(RULES),
                   help=f"comma list of pair rules (default all: {','.join(RULES)})")
    p.add_argument("--algorithms", default="all",
                   help="'all' or a comma list of pgpe, sys_mpgpe_k5, sys_mpgpe_k10")
    p.add_argument("--evaluations-at", default="",
                   help="per-P evaluation budgets overriding --evaluations, e.g. "
                        "'1000:2000000,100:1000000' (equal wall-clock designs)")
    fig7_map.add_loop_options(p)  # one loop per P
    p.add_argument("--analyse", default=None, help="only redo the report of this folder")
    p.add_argument("--at-seconds", type=cli.positive_float, default=None,
                   help="with --analyse: also the balancing counts at the last log point "
                        "within this many seconds of each P's loop (wall_clock.csv)")
    return p


def strategy_for(pairs: int, rule: str):
    """``strategy_of(name, k)`` for :func:`fig7_map_run.make_groups`: the map's strategy
    with ``pairs`` pairs per update and many-pair rule ``rule``."""
    import jax.numpy as jnp

    def strategy_of(name, k):
        extra = {} if name == "PGPE" else {"num_components": k}
        return paper.build(name, 3, paper.PENDULUM_INTERVAL, num_pairs=pairs,
                             pair_rule=rule, dtype=jnp.float32,
                             **paper.rates_for(name, paper.FIG7_RATES), **extra)
    return strategy_of


def budgets(args) -> dict[int, int]:
    """Evaluations per run for every P (``--evaluations`` unless ``--evaluations-at``)."""
    out = {p: args.evaluations for p in args.pairs}
    for item in filter(None, args.evaluations_at.split(",")):
        p, e = (int(x) for x in item.split(":"))
        out[p] = e
    return out


def groups_for(pairs: int, rules, variants, runs: int, seed: int, algorithms="all"):
    """The (algorithm, rule) groups at ``pairs`` pairs with the map's keys; at one pair
    only ``mean`` (every rule is the same update there)."""
    from experiments.studies import fig7_map_run as run

    keep = {"pgpe" if n == "PGPE" else f"sys_mpgpe_k{k}" for n, k in ALGORITHMS}
    if algorithms != "all":
        wanted = set(algorithms.split(","))
        if not wanted <= keep:
            raise SystemExit(f"--algorithms: unknown {sorted(wanted - keep)}; allowed "
                             f"{sorted(keep)}")
        keep = wanted
    out = []
    for rule in (("mean",) if pairs == 1 else rules):
        gs = run.make_groups(variants, fig7_map.ALGORITHMS, strategy_for(pairs, rule), runs,
                             seed, keep)
        out += [g._replace(slug=f"{g.slug}:{rule}") for g in gs]
    return out


def run_pairs(pairs: int, evaluations: int, rules, variants, args) -> tuple[dict, dict]:
    """One compiled loop at ``pairs`` pairs: per-run arrays (with pairs, algorithm, rule)
    and its timing."""
    from experiments.studies import fig7_map_run as run

    updates = evaluations // (2 * pairs)
    if updates < 1:
        raise SystemExit(f"{evaluations} evaluations per run is less than one update of "
                         f"{pairs} pairs ({2 * pairs} evaluations)")
    sub = argparse_copy(args, evaluations=evaluations, log_points=min(args.log_points, updates))
    groups = groups_for(pairs, rules, variants, args.runs, args.seed, args.algorithms)
    t0 = time.perf_counter()
    arrays, timing = run.run_groups(groups, variants, sub)
    timing["total_s"] = time.perf_counter() - t0
    timing["evaluations"] = int(arrays["curve_evaluations"][-1])
    algo, rule = np.char.partition(arrays.pop("group").astype(str), ":")[:, [0, 2]].T
    keep = ("variant_index", "run_index", "centre", "centre_return", "centre_final_qpos",
            "best_return", "best_params", "centre_curve", "mean_curve")
    out = {k: arrays[k] for k in keep}
    n = len(algo)  # per run, so that the parts of several P concatenate
    out.update(algorithm=algo, rule=rule, pairs=np.full(n, pairs),
               evaluations_curve=np.tile(arrays["curve_evaluations"], (n, 1)),
               elapsed_curve=np.tile(np.asarray(timing["chunk_end_s"]), (n, 1)))
    print(f"[many_pairs] P={pairs}: {len(groups)} groups, {timing['evaluations']} "
          f"evaluations per run, {timing['total_s']:.0f} s", flush=True)
    return out, timing


def save(out, parts, meta) -> None:
    """``runs.npz`` (the parts so far, curves cut to the shortest) and ``meta.json``."""
    curves = min(a["centre_curve"].shape[1] for a in parts)
    merged = {k: np.concatenate([a[k][:, -curves:] if k.endswith("_curve") else a[k]
                                 for a in parts]) for k in parts[0]}
    np.savez_compressed(out / "runs.npz", **merged)
    records.write_json(out / "meta.json", meta)


def argparse_copy(args, **changes):
    import argparse

    return argparse.Namespace(**{**vars(args), **changes})


def main(argv=None):
    args = cli.parse_args(build_parser(), argv, defaults=dict(pairs=list(PAIRS)),
                          quick=dict(runs=2, evaluations=400, log_points=2, pairs=[1, 10]))
    if args.analyse is not None:
        return report.report(args.analyse, at_seconds=args.at_seconds)
    rules = [r for r in args.rules.split(",") if r]
    bad = sorted(set(rules) - set(RULES))
    if bad:
        raise SystemExit(f"--rules: unknown {bad}; allowed {list(RULES)}")
    variants = fig7_map.select(args.variants)
    if args.quick:  # short episodes, same code
        variants = [dict(v, num_steps=v["num_steps"] // 25) for v in variants]
    meta = records.metadata(args, variants=variants, algorithms=ALGORITHMS, rules=rules,
                            pairs=args.pairs, rates=dict(paper.FIG7_RATES))
    parts, meta["timing"] = [], {}
    for p, evaluations in budgets(args).items():
        arrays, meta["timing"][str(p)] = run_pairs(p, evaluations, rules, variants, args)
        parts.append(arrays)
        save(args.out, parts, meta)  # after every P: --analyse works on a cut-short study
    summary = report.report(args.out)
    records.write_manifest(args.out, meta, figure="fig7", experiment=EXPERIMENT)
    return summary


if __name__ == "__main__":
    main()
