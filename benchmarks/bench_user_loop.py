"""The loop users call, next to the bare step loop and evosax: paper protocol throughput.

200-D Rastrigin, 100 vmapped runs, one symmetric pair per update (PGPE, SyS-MPGPE at the
paper's Fig. 2 step sizes). For every budget ``E`` (evaluations per run, ``--evals``), in
one process, with the repeats of all variants interleaved:

* ``optimize``: ``jpgpe.optimize(strategy, rastrigin, key, num_evaluations=E,
  num_runs=100)`` exactly as a user calls it -- its defaults, progress bar and 200 log
  points included; ``--no-progress-too`` adds ``progress=False``. Timed per call after one
  warm-up call with the same arguments (a user's second run); the warm-up (``first_s``)
  is the cold call, compilation included.
* ``bare``: :func:`jpgpe.loop.steps.bare_loop` vmapped over the runs, compiled once
  (``jit(...).lower().compile()``), timed per call: ask, fitness, tell and nothing else.
* ``evosax``: evosax's PGPE (population 2) in the same bare ``lax.scan`` + ``vmap``, if
  evosax is installed (``pip install -e ".[compare]"``).
* ``optimize (base <sha>)``, with ``--base COMMIT`` (or a ``jpgpe-<sha>.tar`` of ``git
  archive <sha> jpgpe``): that version's own ``optimize``, called the same way, in the same
  process (:func:`benchmarks.compare_versions.import_commit`): did a change to the loop pay?
* ``optimize(unroll=u)``, with ``--unrolls 2,4``: the same call with ``unroll=u``.

Reported: median seconds per call, evaluations/s, and the per-repeat ratios
``optimize / bare`` and ``jpgpe / evosax`` (medians of paired ratios).

    python -m benchmarks.bench_user_loop                 # E = 2e4 and 2e5
    python -m benchmarks.bench_user_loop --quick         # CI size
"""
from __future__ import annotations

import time

from experiments import paper
from tools import reporting

from benchmarks import common, compare_versions

FIG2 = paper.FIGURES["fig2"]
NAMES = ("PGPE", "SysMPGPE")


def _optimize_call(strategy, fitness, key, evals, runs, progress, lib=None, **options):
    import jpgpe

    lib = lib or jpgpe

    def call():
        return lib.optimize(strategy, fitness, key, num_evaluations=evals, num_runs=runs,
                            progress=progress, **options).best_reward

    return call


def variants(args, evals):
    """``{name: (zero-argument call, info)}`` of every loop at budget ``evals``."""
    import jax

    from jpgpe.tasks.rastrigin import rastrigin

    key = jax.random.key(args.seed)
    out = {}
    for name in args.strategies.split(","):
        s = common.strategy(name, args.dim)
        updates = evals // s.population_size
        info = {"strategy": name, "population": s.population_size, "updates": updates}
        for progress in (True, False) if args.no_progress_too else (True,):
            loop = "optimize" if progress else "optimize(progress=False)"
            out[f"{name}/{loop}"] = (_optimize_call(s, rastrigin, key, evals, args.runs, progress),
                                     {**info, "loop": loop})
        for u in args.unrolls:
            out[f"{name}/optimize(unroll={u})"] = (
                _optimize_call(s, rastrigin, key, evals, args.runs, True, unroll=u),
                {**info, "loop": f"optimize(unroll={u})"})
        if args.base_lib is not None:
            lib, sha = args.base_lib
            old = compare_versions.make(lib, name, args.dim)
            out[f"{name}/base"] = (_optimize_call(old, rastrigin, key, evals, args.runs, True, lib),
                                   {**info, "loop": f"optimize (base {sha})"})
        call, compile_s = common.compiled_runs(s, rastrigin, updates, args.runs, key)
        out[f"{name}/bare"] = (call, {**info, "loop": "bare", "compile_s": compile_s})
    if args.evosax:
        from benchmarks import bench_evosax

        updates = evals // 2
        call, compile_s = bench_evosax.evosax_runs(args.dim, updates, rastrigin, args.runs, key)
        out["evosax PGPE/bare"] = (call, {"strategy": "evosax PGPE", "population": 2,
                                          "updates": updates, "loop": "bare",
                                          "compile_s": compile_s})
    return out


def first_calls(calls) -> dict:
    """Seconds of the first (cold) call of each variant."""
    first = {}
    for name, (fn, _) in calls.items():
        t0 = time.perf_counter()
        common.block(fn())
        first[name] = time.perf_counter() - t0
    return first


def measure(args, evals) -> tuple[list[dict], dict]:
    calls = variants(args, evals)
    first = first_calls(calls)
    timed = common.interleaved({k: fn for k, (fn, _) in calls.items()}, args.repeats, warmup=0)
    rows = []
    for name, st in timed.items():
        info = calls[name][1]
        n = args.runs * info["updates"] * info["population"]
        rows.append({**info, "evals_per_run": evals, **st, "first_s": first[name],
                     "evals_per_s": n / st["median_s"]})
    ratios = {}
    for name in args.strategies.split(","):
        bare = timed[f"{name}/bare"]["all_s"]
        for loop in ("optimize", "optimize(progress=False)",
                     *(f"optimize(unroll={u})" for u in args.unrolls)):
            if f"{name}/{loop}" in timed:
                ratios[f"E={evals} {name}: {loop} / bare"] = common.paired_ratio(
                    bare, timed[f"{name}/{loop}"]["all_s"])
        if f"{name}/base" in timed:
            ratios[f"E={evals} {name}: optimize / base optimize"] = common.paired_ratio(
                timed[f"{name}/base"]["all_s"], timed[f"{name}/optimize"]["all_s"])
        if args.evosax:
            ratios[f"E={evals} {name} optimize / evosax bare"] = common.paired_ratio(
                timed["evosax PGPE/bare"]["all_s"], timed[f"{name}/optimize"]["all_s"])
    return rows, ratios


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--evals", default=None, help="comma list of budgets per run (default 20000,200000)")
    p.add_argument("--runs", type=int, default=FIG2.runs)
    p.add_argument("--dim", type=int, default=FIG2.num_params)
    p.add_argument("--strategies", default=",".join(NAMES))
    p.add_argument("--no-progress-too", action="store_true", help="also time progress=False")
    p.add_argument("--unrolls", default="",
                   help="also time optimize with each of these unroll values (comma list)")
    p.add_argument("--base", default=None,
                   help="also time this commit's optimize (a sha, or a jpgpe-<sha>.tar)")
    args = p.parse_args(argv)
    args.unrolls = [int(u) for u in args.unrolls.split(",") if u]
    args.base_lib = compare_versions.import_commit(args.base) if args.base else None
    budgets = [int(float(x)) for x in (args.evals or ("2000" if args.quick else "20000,200000")).split(",")]
    args.repeats = args.repeats or (2 if args.quick else 5)
    try:
        import evosax  # noqa: F401
        args.evosax = True
    except ImportError:
        args.evosax = False
    print(f"# user loop: {args.dim}-D Rastrigin, {args.runs} runs, budgets {budgets}, "
          f"{args.repeats} repeats (median)")
    print("#", common.describe_machine(), flush=True)
    rows, ratios = [], {}
    for evals in budgets:
        r, q = measure(args, evals)
        rows += r
        ratios.update(q)
    reporting.print_table(rows, ["strategy", "loop", "evals_per_run", "first_s", "median_s",
                                 "iqr_s", "evals_per_s"], align="right")
    print("\nspeed ratios, median of per-repeat ratios [q1, q3] (> 1: the first is faster):")
    for k, r in ratios.items():
        print(f"  {k:48s} {r['median']:.3f}  [{r['q1']:.3f}, {r['q3']:.3f}]")
    path = common.write_json("user_loop", {
        "config": {"num_params": args.dim, "num_runs": args.runs, "budgets": budgets,
                   "base": args.base_lib[1] if args.base_lib else None,
                   "repeats": args.repeats, "quick": args.quick, "evosax": args.evosax},
        "rows": rows, "ratios": ratios}, args.out)
    print(f"wrote {path}")
    return rows, ratios


if __name__ == "__main__":
    main()
