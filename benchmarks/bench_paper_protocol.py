"""Throughput at the paper's protocol: 200-D Rastrigin, 100 independent runs, vmapped.

Each strategy does one small update after another, as in the paper: PGPE and SyS-MPGPE
one symmetric pair (2 evaluations) per update, MPGPE one sample, the (15,100)-ES 100
offspring. Every timing covers the same number of evaluations per run (``--evals``,
default 10⁴ = 5 % of the paper's 2·10⁵ budget: throughput does not depend on the budget,
only the run time does), for all 100 runs at once.

Three loops are timed (``--loops``):

* ``scan``: the bare compiled step loop, :func:`jpgpe.loop.steps.bare_loop` (the
  strategy's ask, the fitness, its tell, in a ``lax.scan`` over the updates; no logging),
  vmapped over the runs. Compile time comes from ``jit(...).lower().compile()``; run time
  is the median of ``--repeats`` calls.
* ``chunk``: ``optimize``'s own chunk function (:func:`jpgpe.loop.steps.make_chunk`, on a
  carry from :func:`~jpgpe.loop.steps.init_carry`: the update plus best-so-far tracking),
  compiled once and timed like ``scan``: the per-update cost of the library loop without
  its per-call overheads.
* ``optimize``: the library loop end to end, ``jpgpe.optimize(..., progress=False)``,
  overheads included. It compiles its chunk afresh on every call (the persistent
  compilation cache is switched on, in a fresh temporary folder, so repeats load the
  executable instead of running XLA again), so its steady-state speed is measured as a
  difference: a call of U updates in one chunk (A) and a call of 2U updates in two chunks
  of the same length (B) compile the same program; the median of B − A is the run time of
  U updates, and A − (B − A) is what a repeated call costs on top (tracing, loading the
  cached executable, setup, the centre evaluation); the first, cold call minus the run
  time is its compile time.

Repeats of all strategies are interleaved (PGPE, SysMPGPE, MPGPE, ES, PGPE, ...), so the
ratios between them are measured side by side.

    python -m benchmarks.bench_paper_protocol            # default size
    python -m benchmarks.bench_paper_protocol --quick    # CI size
"""
from __future__ import annotations

import time

import numpy as np

from experiments import paper
from tools import reporting

from benchmarks import common

FIG2 = paper.FIGURES["fig2"]
NUM_PARAMS = FIG2.num_params
NUM_RUNS = FIG2.runs
#: the ES of the paper protocol: (μ, λ) = (15, 100)
ES_POPULATION = dict(num_parents=15, num_offspring=100)
NAMES = ("PGPE", "SysMPGPE", "MPGPE", "ES")


def strategies(n: int, only=None):
    """The four strategies at the paper's Fig. 2 meta-parameters (ES: (15,100))."""
    names = NAMES if not only else [s for s in only if s in NAMES]
    return {name: common.strategy(name, n, **(ES_POPULATION if name == "ES" else {}))
            for name in names}


def compiled_loop(loop: str, s, fitness, updates: int, runs: int, key):
    """``(fn, args)``: ``updates`` updates of ``runs`` vmapped runs of strategy ``s``.

    ``loop`` "scan": :func:`jpgpe.loop.steps.bare_loop`, on states and keys; "chunk":
    :func:`jpgpe.loop.steps.make_chunk`, on the carry ``optimize`` starts from.
    """
    import jax
    import jax.numpy as jnp

    from jpgpe.loop import steps

    states, keys = common.init_states(s, key, runs)
    if loop == "scan":
        return common.bare_runs(s, fitness, updates), (states, keys)
    carry = steps.init_carry(states, keys, s.num_params, s.dtype or jnp.result_type(float))
    chunk = jax.vmap(steps.make_chunk(s, fitness, 1.0, base=updates), in_axes=(0, None))
    return (lambda c: chunk(c, updates)), (carry,)


def bench_compiled(loop, strats, fitness, evals, runs, repeats, key):
    """Rows of the "scan" or "chunk" loop: compiled once, timed with interleaved repeats."""
    import jax

    calls, rows = {}, {}
    for i, (name, s) in enumerate(strats.items()):
        updates = max(1, evals // s.population_size)
        fn, args = compiled_loop(loop, s, fitness, updates, runs, jax.random.fold_in(key, i))
        compiled, compile_s = common.compile_jit(fn, *args)
        calls[name] = (lambda c=compiled, a=args: c(*a))
        rows[name] = {"strategy": name, "loop": loop, "population": s.population_size,
                      "updates": updates, "evals_per_timing": runs * updates * s.population_size,
                      "compile_s": compile_s}
    timed = common.interleaved(calls, repeats)
    for name, st in timed.items():
        r = rows[name]
        r.update(st)
        r["evals_per_s"] = r["evals_per_timing"] / st["median_s"]
        r["evals_per_s_q1_q3"] = [r["evals_per_timing"] / st["q3_s"], r["evals_per_timing"] / st["q1_s"]]
        r["us_per_update"] = 1e6 * st["median_s"] / r["updates"]
    return list(rows.values())


def bench_optimize(strats, fitness, evals, runs, repeats, key):
    import jax
    import jpgpe

    def call(s, updates, points):
        res = jpgpe.optimize(s, fitness, key, num_evaluations=updates * s.population_size,
                             num_runs=runs, num_log_points=points, progress=False)
        return jax.block_until_ready(res.final_state)

    common.enable_compilation_cache()
    a = {name: [] for name in strats}
    b = {name: [] for name in strats}
    updates = {name: max(1, evals // s.population_size) for name, s in strats.items()}
    first = {}
    for name, s in strats.items():  # warm-up: the cold compilation, first-touch
        t0 = time.perf_counter()
        call(s, updates[name], 1)
        first[name] = time.perf_counter() - t0
    for _ in range(repeats):
        for name, s in strats.items():
            t0 = time.perf_counter()
            call(s, updates[name], 1)
            a[name].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            call(s, 2 * updates[name], 2)
            b[name].append(time.perf_counter() - t0)
    rows = []
    for name, s in strats.items():
        diff = np.asarray(b[name]) - np.asarray(a[name])
        st = common.stats(diff)
        u = updates[name]
        n_evals = runs * u * s.population_size
        rows.append({
            "strategy": name, "loop": "optimize", "population": s.population_size,
            "updates": u, "evals_per_timing": n_evals, **st,
            "evals_per_s": n_evals / st["median_s"] if st["median_s"] > 0 else float("nan"),
            "us_per_update": 1e6 * st["median_s"] / u,
            "call_overhead_s": float(np.median(a[name]) - st["median_s"]),
            "first_call_s": first[name],
            "compile_s": first[name] - st["median_s"],
            "call_A_median_s": float(np.median(a[name])), "call_B_median_s": float(np.median(b[name])),
        })
    return rows


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--evals", type=int, default=None,
                   help="evaluations per run per timing (default 10000; --quick 400)")
    p.add_argument("--runs", type=int, default=NUM_RUNS)
    p.add_argument("--dim", type=int, default=NUM_PARAMS)
    p.add_argument("--strategies", default="PGPE,SysMPGPE,MPGPE,ES")
    p.add_argument("--loops", default="scan,chunk,optimize", help="comma list of scan, chunk, optimize")
    args = p.parse_args(argv)
    evals = args.evals or (400 if args.quick else 10_000)
    repeats = args.repeats or (2 if args.quick else 5)

    import jax

    from jpgpe.tasks.rastrigin import rastrigin

    key = jax.random.key(args.seed)
    strats = strategies(args.dim, args.strategies.split(","))
    loops = args.loops.split(",")
    print(f"# paper protocol: {args.dim}-D Rastrigin, {args.runs} vmapped runs, "
          f"{evals} evaluations per run per timing, {repeats} repeats (median)")
    print("#", common.describe_machine(), flush=True)
    rows = []
    for loop in ("scan", "chunk"):
        if loop in loops:
            rows += bench_compiled(loop, strats, rastrigin, evals, args.runs, repeats, key)
    if "optimize" in loops:
        rows += bench_optimize(strats, rastrigin, evals, args.runs, repeats, key)
    ref = {r["loop"]: r["evals_per_s"] for r in rows if r["strategy"] == "PGPE"}
    for r in rows:
        if r["loop"] in ref:
            r["vs_PGPE"] = r["evals_per_s"] / ref[r["loop"]]
    reporting.print_table(rows, ["strategy", "loop", "population", "updates", "compile_s",
                                 "call_overhead_s", "median_s", "iqr_s", "us_per_update",
                                 "evals_per_s", "vs_PGPE"], align="right")
    path = common.write_json("paper_protocol", {
        "config": {"num_params": args.dim, "num_runs": args.runs, "evals_per_run_per_timing": evals,
                   "paper_budget_per_run": FIG2.evaluations, "repeats": repeats, "quick": args.quick,
                   "fitness": "jpgpe.tasks.rastrigin.rastrigin (maximised)",
                   "strategies": {k: repr(v) for k, v in strats.items()}},
        "rows": rows}, args.out)
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
