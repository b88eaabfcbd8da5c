"""jpgpe vs evosax's PGPE, side by side, at the paper's protocol, in one process.

Workload (the same for every variant): 200-D Rastrigin, 100 independent runs vmapped,
population 2 (one symmetric pair) per update, ``--updates`` updates per timing, each
variant a bare jit-compiled ``lax.scan`` over the updates (split the key, ask, evaluate,
tell; for jpgpe :func:`jpgpe.loop.steps.bare_loop`), on the same device. Repeats are interleaved (jpgpe PGPE, SyS-MPGPE, evosax PGPE,
floor, jpgpe PGPE, ...), and ratios are medians of the per-repeat ratios.

Variants:

* ``jpgpe.PGPE``: one Gaussian, symmetric sampling, the paper's normalised updates, at
  the standard step sizes (:data:`experiments.paper.STANDARD_RATES`).
* ``jpgpe.SysMPGPE``: K = 10 components per parameter, the same step sizes.
* ``evosax.PGPE``: evosax's defaults (centred-rank fitness shaping, ClipUp on the mean, σ
  change limited to ±20 %); it minimises, so it is given −Rastrigin (the same task,
  maximised); the negation is one op on two numbers.
* ``floor``: no strategy at all: draw ε ~ N(0, 1)ⁿ, evaluate μ ± ε, fold the rewards into
  the carry. What any PGPE must at least do per update.

evosax is not a dependency of jpgpe (``pip install evosax`` to run this); without it the
script says so, writes a JSON marked ``skipped`` and exits 0.

    python -m benchmarks.bench_evosax [--quick] [--updates U] [--out PATH]
"""
from __future__ import annotations

import sys

from experiments import paper
from tools import reporting

from benchmarks import common

NUM_PARAMS = paper.FIGURES["fig2"].num_params
NUM_RUNS = paper.FIGURES["fig2"].runs
BOX = paper.RASTRIGIN_INTERVAL


def evosax_scan(n: int, num_updates: int, fitness_fn, unroll: int = 1):
    """``(states, keys) -> (states, keys)`` for evosax's PGPE (population 2), vmapped."""
    import jax
    import jax.numpy as jnp
    from evosax.algorithms import PGPE as EvoPGPE

    strategy = EvoPGPE(population_size=2, solution=jnp.zeros(n))
    params = strategy.default_params

    def init(key):
        k_init, k_mean = jax.random.split(key)
        mean = jax.random.uniform(k_mean, (n,), minval=BOX[0], maxval=BOX[1])
        return strategy.init(k_init, mean, params)

    def step(carry, _):
        state, key = carry
        key, k_ask, k_tell = jax.random.split(key, 3)
        population, state = strategy.ask(k_ask, state, params)
        fitness = -fitness_fn(population)  # evosax minimises: -Rastrigin = maximise it
        state, _ = strategy.tell(k_tell, population, fitness, state, params)
        return (state, key), None

    def one_run(state, key):
        return jax.lax.scan(step, (state, key), None, length=num_updates, unroll=unroll)[0]

    return jax.vmap(init), jax.vmap(one_run), repr(strategy.optimizer) if hasattr(strategy, "optimizer") else ""


def evosax_runs(n: int, num_updates: int, fitness_fn, num_runs: int, key, unroll: int = 1):
    """``(call, compile_s)``: :func:`evosax_scan` from fresh states, compiled; ``call()`` runs it."""
    import jax

    init, run, _ = evosax_scan(n, num_updates, fitness_fn, unroll)
    k_init, k_loop = jax.random.split(key)
    states = jax.jit(init)(jax.random.split(k_init, num_runs))
    keys = jax.random.split(k_loop, num_runs)
    compiled, compile_s = common.compile_jit(run, states, keys)
    return (lambda: compiled(states, keys)), compile_s


def floor_scan(n: int, num_updates: int, fitness_fn, unroll: int = 1):
    """Sampling and evaluating only: the cost floor of one symmetric pair per update."""
    import jax
    import jax.numpy as jnp

    def step(carry, _):
        mean, key = carry
        key, k = jax.random.split(key)
        eps = jax.random.normal(k, (1, n), mean.dtype)
        r = fitness_fn(jnp.concatenate([mean + eps, mean - eps]))
        # fold the rewards in, so nothing is dead code and every step depends on the last
        return (mean + 1e-9 * (r[0] - r[1]), key), None

    def one_run(mean, key):
        return jax.lax.scan(step, (mean, key), None, length=num_updates, unroll=unroll)[0]

    return jax.vmap(one_run)


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--updates", type=int, default=None,
                   help="updates per timing (default 5000 = 10⁴ evaluations per run; --quick 200)")
    p.add_argument("--runs", type=int, default=NUM_RUNS)
    p.add_argument("--dim", type=int, default=NUM_PARAMS)
    p.add_argument("--unroll", type=int, default=1,
                   help="updates per loop iteration of every variant's lax.scan (default 1)")
    common.add_fitness_option(p)
    args = p.parse_args(argv)
    updates = args.updates or (200 if args.quick else 5000)
    repeats = args.repeats or (3 if args.quick else 7)

    try:
        import evosax  # noqa: F401
        from evosax.algorithms import PGPE as _  # noqa: F401
    except ImportError as e:
        msg = (f"evosax is not installed ({e}); this comparison is optional: "
               "pip install evosax  (it is not a dependency of jpgpe). Skipped.")
        print(msg)
        path = common.write_json("evosax", {"skipped": True, "reason": msg}, args.out)
        print(f"wrote {path}")
        return 0

    import jax

    from jpgpe import platforms

    rastrigin = common.rastrigin_fn(args.fitness)

    n, runs = args.dim, args.runs
    key = jax.random.key(args.seed)
    print(f"# jpgpe vs evosax: {n}-D Rastrigin, {runs} vmapped runs, population 2, "
          f"{updates} updates per timing, {repeats} interleaved repeats (median)")
    print("#", common.describe_machine(), flush=True)

    calls, info = {}, {}
    for i, name in enumerate(("PGPE", "SysMPGPE")):
        s = common.strategy(name, n, rates="standard")
        calls[f"jpgpe.{name}"], c = common.compiled_runs(s, rastrigin, updates, runs,
                                                         jax.random.fold_in(key, i), args.unroll)
        info[f"jpgpe.{name}"] = {"compile_s": c, "strategy": repr(s)}

    calls["evosax.PGPE"], c = evosax_runs(n, updates, rastrigin, runs, jax.random.fold_in(key, 7),
                                          args.unroll)
    info["evosax.PGPE"] = {"compile_s": c, "strategy": "evosax.algorithms.PGPE(population_size=2) defaults",
                           "evosax_version": reporting.version_of("evosax")}

    means = jax.random.uniform(jax.random.fold_in(key, 9), (runs, n), minval=BOX[0], maxval=BOX[1])
    f_keys = jax.random.split(jax.random.fold_in(key, 10), runs)
    with platforms.cpu_lowerings():  # the floor of jpgpe's update, compiled as its loop
        compiled, c = common.compile_jit(floor_scan(n, updates, rastrigin, args.unroll), means,
                                         f_keys)
    calls["floor"] = lambda: compiled(means, f_keys)
    info["floor"] = {"compile_s": c, "strategy": "normal noise + evaluate μ ± ε, no update"}

    timed = common.interleaved(calls, repeats)
    rows = common.rate_rows(timed, info, runs * updates * 2, updates)
    t = {name: st["all_s"] for name, st in timed.items()}
    ratios = {
        # evaluations/s ratio a/b = time b / time a, per repeat
        "jpgpe_PGPE_over_evosax_PGPE": common.paired_ratio(t["evosax.PGPE"], t["jpgpe.PGPE"]),
        "SysMPGPE_over_jpgpe_PGPE": common.paired_ratio(t["jpgpe.PGPE"], t["jpgpe.SysMPGPE"]),
        "SysMPGPE_over_evosax_PGPE": common.paired_ratio(t["evosax.PGPE"], t["jpgpe.SysMPGPE"]),
        "jpgpe_PGPE_over_floor": common.paired_ratio(t["floor"], t["jpgpe.PGPE"]),
        "evosax_PGPE_over_floor": common.paired_ratio(t["floor"], t["evosax.PGPE"]),
    }
    reporting.print_table(rows, ["variant", "compile_s", "median_s", "iqr_s", "us_per_update",
                                 "evals_per_s"], align="right")
    common.print_ratios(ratios)
    targets = {"jpgpe PGPE >= 2x evosax PGPE": ratios["jpgpe_PGPE_over_evosax_PGPE"]["median"] >= 2.0,
               "SyS-MPGPE >= 0.5x jpgpe PGPE": ratios["SysMPGPE_over_jpgpe_PGPE"]["median"] >= 0.5}
    for k, ok in targets.items():
        print(f"  target {k}: {'met' if ok else 'NOT met'}")
    path = common.write_json("evosax", {
        "skipped": False,
        "config": {"num_params": n, "num_runs": runs, "population": 2, "updates_per_timing": updates,
                   "repeats": repeats, "quick": args.quick, "fitness": args.fitness,
                   "unroll": args.unroll},
        "rows": rows, "ratios": ratios, "targets_met": targets}, args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
