"""Throughput at the paper's protocol: 200-D Rastrigin, 100 independent runs, vmapped.

Each strategy does one small update after another, as in the paper: PGPE and SyS-MPGPE
one symmetric pair (2 evaluations) per update, MPGPE one sample, the (15,100)-ES 100
offspring. Every timing covers the same number of evaluations per run (``--evals``,
default 10⁴ = 5 % of the paper's 2·10⁵ budget: throughput does not depend on the budget,
only the run time does), for all 100 runs at once.

Two loops are timed:

* ``scan``: the strategy's ``ask``/``tell`` in a bare jit-compiled ``lax.scan`` over the
  updates, vmapped over the runs (no logging). Compile time comes from
  ``jit(...).lower().compile()``; run time is the median of ``--repeats`` calls.
* ``optimize``: the library loop, ``jpgpe.optimize(..., progress=False)``. It compiles its
  chunk afresh on every call (the persistent compilation cache is switched on, in a fresh
  temporary folder, so repeats load the executable instead of running XLA again), so its
  steady-state speed is measured as a difference: a call
  of U updates in one chunk (A) and a call of 2U updates in two chunks of the same length
  (B) compile the same program; the median of B − A is the run time of U updates, and
  A − (B − A) is what a repeated call costs on top (tracing, loading the cached executable,
  setup, the centre evaluation); the first, cold call minus the run time is its compile time.

* ``chunk`` (``--loops scan,chunk,optimize``): ``optimize``'s own chunk function (private
  ``jpgpe.run._make_chunk``) compiled once and timed directly, like ``scan``. A direct check
  found it costs the same per update as ``scan`` while the ``optimize`` difference B − A came
  out about 25 % lower on a CPU (cause not established), so ``chunk`` is the precise number
  for the library loop; ``optimize`` remains the end-to-end view, overheads included.

Repeats of all strategies are interleaved (PGPE, SysMPGPE, MPGPE, ES, PGPE, ...), so the
ratios between them are measured side by side.

    python benchmarks/bench_paper_protocol.py            # default size
    python benchmarks/bench_paper_protocol.py --quick    # CI size
"""
from __future__ import annotations

import time

import numpy as np

try:
    from benchmarks import common
except ImportError:  # run as a script: benchmarks/ is on sys.path, the repo root is not yet
    import common  # type: ignore[no-redef]

NUM_PARAMS = 200
NUM_RUNS = 100


def strategies(n: int, only=None):
    """The four strategies at the paper's Fig. 2 meta-parameters (ES: (15,100))."""
    import jpgpe

    box = (-5.12, 5.12)
    made = {
        "PGPE": lambda: jpgpe.PGPE(n, box, num_pairs=1, lr_mu=0.0125, lr_sigma=0.0125),
        "SysMPGPE": lambda: jpgpe.SysMPGPE(n, box, num_components=10, num_pairs=1,
                                           lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625),
        "MPGPE": lambda: jpgpe.MPGPE(n, box, num_components=10, num_samples=1,
                                     lr_mu=0.025, lr_sigma=0.025, lr_pi=0.0125),
        "ES": lambda: jpgpe.ES(n, box, num_parents=15, num_offspring=100),
    }
    names = list(made) if not only else [s for s in only if s in made]
    return {name: made[name]() for name in names}


def bench_scan(strats, fitness, evals, runs, repeats, key):
    import jax

    calls, rows = {}, {}
    for i, (name, s) in enumerate(strats.items()):
        updates = max(1, evals // s.population_size)
        states, keys = common.init_states(s, jax.random.fold_in(key, i), runs)
        compiled, compile_s = common.compile_jit(common.bare_scan(s, fitness, updates), states, keys)
        calls[name] = (lambda c=compiled, a=(states, keys): c(*a))
        rows[name] = {"strategy": name, "loop": "scan", "population": s.population_size,
                      "updates": updates, "evals_per_timing": runs * updates * s.population_size,
                      "compile_s": compile_s}
    return _timed_rows(calls, rows, repeats)


def _timed_rows(calls, rows, repeats):
    """Time ``calls`` interleaved and add medians, evaluations/s and µs per update to ``rows``."""
    timed = common.interleaved(calls, repeats)
    for name, st in timed.items():
        r = rows[name]
        r.update(st)
        r["evals_per_s"] = r["evals_per_timing"] / st["median_s"]
        r["evals_per_s_q1_q3"] = [r["evals_per_timing"] / st["q3_s"], r["evals_per_timing"] / st["q1_s"]]
        r["us_per_update"] = 1e6 * st["median_s"] / r["updates"]
    return list(rows.values())


def bench_chunk(strats, fitness, evals, runs, repeats, key):
    """The library loop's own chunk (``jpgpe.run._make_chunk``, private), compiled once and
    timed directly: the per-update cost of ``optimize`` without its per-call overheads."""
    import jax
    import jax.numpy as jnp
    from jpgpe import run as jrun

    calls, rows = {}, {}
    for i, (name, s) in enumerate(strats.items()):
        updates = max(1, evals // s.population_size)
        states, keys = common.init_states(s, jax.random.fold_in(key, i), runs)
        carry = jrun._Carry(state=states, key=jax.random.key_data(keys),
                            best_reward=jnp.full((runs,), -jnp.inf),
                            best_params=jnp.zeros((runs, s.num_params)),
                            num_nonfinite=jnp.zeros((runs,), jnp.int32))
        chunk = jax.vmap(jrun._make_chunk(s, fitness, 1.0), in_axes=(0, None))
        compiled, compile_s = common.compile_jit(chunk, carry, updates, static_argnums=(1,))
        calls[name] = (lambda c=compiled, a=carry: c(a))
        rows[name] = {"strategy": name, "loop": "chunk", "population": s.population_size,
                      "updates": updates, "evals_per_timing": runs * updates * s.population_size,
                      "compile_s": compile_s}
    return _timed_rows(calls, rows, repeats)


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
    if "scan" in loops:
        rows += bench_scan(strats, rastrigin, evals, args.runs, repeats, key)
    if "chunk" in loops:
        try:
            rows += bench_chunk(strats, rastrigin, evals, args.runs, repeats, key)
        except (AttributeError, TypeError) as e:  # private API changed
            print(f"chunk loop not measured ({type(e).__name__}: {e})")
    if "optimize" in loops:
        rows += bench_optimize(strats, rastrigin, evals, args.runs, repeats, key)
    ref = {r["loop"]: r["evals_per_s"] for r in rows if r["strategy"] == "PGPE"}
    for r in rows:
        if r["loop"] in ref:
            r["vs_PGPE"] = r["evals_per_s"] / ref[r["loop"]]
    common.print_table(rows, ["strategy", "loop", "population", "updates", "compile_s",
                              "call_overhead_s", "median_s", "iqr_s", "us_per_update",
                              "evals_per_s", "vs_PGPE"])
    path = common.write_json("paper_protocol", {
        "config": {"num_params": args.dim, "num_runs": args.runs, "evals_per_run_per_timing": evals,
                   "paper_budget_per_run": 200_000, "repeats": repeats, "quick": args.quick,
                   "fitness": "jpgpe.tasks.rastrigin.rastrigin (maximised)",
                   "strategies": {k: repr(v) for k, v in strats.items()}},
        "rows": rows}, args.out)
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
