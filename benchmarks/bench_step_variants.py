"""Kernels and time of the bare step under variants that would change its results.

The bare step loop (:func:`jpgpe.loop.steps.bare_loop`, 200-D, 100 vmapped runs, one pair)
with one thing changed at a time, each compiled and read as kernels per update (the
static count of :mod:`benchmarks.kernels_per_update`) and timed per call (median; all
variants of a strategy and budget interleaved, ``speed_over_jpgpe`` the per-repeat ratio of
jpgpe's own loop's time to the variant's):

* ``keys``: the loop key split every update (jpgpe's loop) or each update's key made as
  ``fold_in(key, t)`` from the run's key and the update's index (no key in the carry).
  The second gives every run other random numbers: a different, equally valid stream.
* ``lowering``: the loop compiled with JAX's own CPU rule for threefry (a loop of rounds
  per draw) instead of jpgpe's (:func:`jpgpe.platforms.cpu_lowerings`; the same bits).
* ``fitness``: Rastrigin as jpgpe writes it; with ``floor(x + 1/2)`` for ``round(x)``;
  with ``jnp.cos`` (:func:`jpgpe.tasks.rastrigin.rastrigin_reference`); unclipped; and
  the sum of squares: which parts of the fitness keep its elementwise work out of the
  reduction's kernel on a GPU.

    python -m benchmarks.bench_step_variants             # E = 2e3 and 2e4
    python -m benchmarks.bench_step_variants --quick     # CPU smoke size
"""
from __future__ import annotations

import contextlib

import numpy as np

from benchmarks import common


def counter_key_loop(strategy, fitness_fn, num_updates: int):
    """``run(state, key) -> state``: the bare loop with update t's key ``fold_in(key, t)``."""
    import jax
    import jax.numpy as jnp

    from jpgpe.loop import steps

    step = steps.ask_evaluate_tell(strategy, fitness_fn)

    def run(state, key):
        body = lambda s, t: (step(s, jax.random.fold_in(key, t))[0], None)  # noqa: E731
        return jax.lax.scan(body, state, jnp.arange(num_updates))[0]

    return run


def fitness_variants() -> dict:
    """``{name: fitness}``: Rastrigin and its rewritten parts (see the module docstring)."""
    import jax.numpy as jnp

    from jpgpe.tasks import rastrigin as ras

    def floor_cos(x):  # cos(2πx) with x − floor(x + 1/2) for x − round(x)
        a = jnp.abs(x - jnp.floor(x + 0.5))
        u = 2.0 * np.pi * jnp.minimum(a, 0.5 - a)
        poly = jnp.zeros_like(u)
        for c in reversed(ras._COS_TERMS[:7]):
            poly = u * u * (c + poly)
        return jnp.where(a <= 0.25, 1.0, -1.0) * (1.0 + poly)

    return {"rastrigin": ras.rastrigin,
            "floor_round": lambda x: ras._rastrigin(x, floor_cos),
            "reference_cos": ras.rastrigin_reference,
            "unclipped": lambda x: 10.0 * x.shape[-1] + jnp.sum(
                x * x - 10.0 * ras.cos_2pi(x), axis=-1),
            "sum_of_squares": lambda x: jnp.sum(x * x, axis=-1)}


def loops(strategy, updates: int) -> dict:
    """``{(kind, variant): run(state, key)}`` for one strategy."""
    from jpgpe.loop import steps
    from jpgpe.tasks.rastrigin import rastrigin

    out = {("keys", "split"): steps.bare_loop(strategy, rastrigin, updates),
           ("keys", "fold_in"): counter_key_loop(strategy, rastrigin, updates),
           ("lowering", "jax_cpu_rule"): steps.bare_loop(strategy, rastrigin, updates)}
    for name, fit in fitness_variants().items():
        out[("fitness", name)] = steps.bare_loop(strategy, fit, updates)
    return out


def measure(name: str, evals: int, args) -> list[dict]:
    import jax

    from benchmarks import kernels_per_update as kpu
    from jpgpe import platforms

    s = common.strategy(name, args.dim)
    updates = evals // s.population_size
    states, keys = common.init_states(s, jax.random.key(args.seed), args.runs)
    rows, calls = [], {}
    for (kind, variant), run in loops(s, updates).items():
        lowerings = (contextlib.nullcontext() if kind == "lowering"
                     else platforms.cpu_lowerings())  # as optimize compiles its loop
        with lowerings:
            compiled, compile_s = common.compile_jit(jax.vmap(run), states, keys)
        calls[variant] = lambda compiled=compiled: compiled(states, keys)
        rows.append({"strategy": name, "evals_per_run": evals, "kind": kind,
                     "variant": variant, "compile_s": compile_s,
                     "kernels_per_update": kpu.static_count(compiled.as_text())["kernels"]
                     / updates})
    timed = common.interleaved(calls, args.repeats)  # every variant side by side
    for row in rows:
        row.update(timed[row["variant"]], speed_over_jpgpe=common.paired_ratio(
            timed["split"]["all_s"], timed[row["variant"]]["all_s"])["median"])
    return rows


def main(argv=None):
    from tools import reporting

    p = common.parser(__doc__)
    p.add_argument("--evals", default=None, help="comma list of budgets per run (2000,20000)")
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--dim", type=int, default=200)
    p.add_argument("--strategies", default="PGPE,SysMPGPE")
    args = p.parse_args(argv)
    if args.quick:
        args.runs, args.dim, args.evals = 2, 6, args.evals or "40"
    args.repeats = args.repeats or (2 if args.quick else 7)
    budgets = [int(e) for e in (args.evals or "2000,20000").split(",")]
    print(f"# step variants: {args.dim}-D, {args.runs} runs, budgets {budgets}")
    print("#", common.describe_machine(), flush=True)
    rows = [row for name in args.strategies.split(",") for e in budgets
            for row in measure(name, e, args)]
    reporting.print_table(rows, ["strategy", "evals_per_run", "kind", "variant",
                                 "kernels_per_update", "median_s", "speed_over_jpgpe"])
    path = common.write_json("step_variants", {"runs": args.runs, "dim": args.dim,
                                               "rows": rows}, args.out)
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
