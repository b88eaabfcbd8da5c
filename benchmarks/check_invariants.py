"""Long-run invariants of every strategy under random and adversarial rewards.

    python -m benchmarks.check_invariants                  # 10^6 updates each (minutes)
    python -m benchmarks.check_invariants --updates 20000  # a shorter run
    python -m benchmarks.check_invariants --quick          # CI size (seconds)

Each strategy runs ``--updates`` updates on each reward source below at once (one lane
of a ``vmap`` per source, one compiled ``lax.scan``), and after **every** update the check
records:

* π on the simplex: every column of π sums to 1 (to float rounding) and no weight is
  negative or non-finite;
* σ > 0 and finite, μ and the baseline finite, the best reward finite (or −∞ while
  no finite reward has been seen);
* the σ rule: with ``sigma_positive_only`` (the default) and the plain step one update
  shrinks σ by at most the factor 1 − α_σ (the normalised factor is at most 1), so σ stays
  positive by the rule; the floor ``jpgpe.updates.MIN_STD`` only ever raises σ;
* for the ES: parents finite, step sizes within ``[min_step, max_step]``.

Reward sources (``params`` do not matter to them; every update draws fresh rewards):
``cauchy`` (standard Cauchy × 100), ``huge`` (±1e30, random signs), ``alternating``
(|Cauchy| × 10 with the sign alternating between samples and between updates),
``plateau`` (every reward equal: zero denominators), ``nonfinite`` (Cauchy with a fifth of
the rewards NaN or ±inf, and one update in ten with no finite reward), ``drift`` (a
reward level that grows by 1e25 per update: the best seen keeps rising).

Exits with status 1 if any invariant failed. Writes
``benchmarks/results/check_invariants-<backend>.json`` (or ``--out``).
"""
from __future__ import annotations

import sys
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jpgpe

#: reward sources, in the order of their vmap lanes
SOURCES = ("cauchy", "huge", "alternating", "plateau", "nonfinite", "drift")
Array = jax.Array


def strategies(num_params: int = 5) -> dict[str, Callable[[], jpgpe.strategy.Strategy]]:
    """Every strategy, with the switches that change how σ and π move."""
    n, box = num_params, (-2.0, 2.0)
    return {
        "PGPE": lambda: jpgpe.PGPE(n, box, num_pairs=4),
        "PGPE-baseline": lambda: jpgpe.PGPE(n, box, sampling="baseline", num_samples=3),
        "MPGPE": lambda: jpgpe.MPGPE(n, box),
        "SysMPGPE": lambda: jpgpe.SysMPGPE(n, box),
        "SysMPGPE-4pairs": lambda: jpgpe.SysMPGPE(n, box, num_components=5, num_pairs=4),
        "SysMPGPE-sigma-all": lambda: jpgpe.SysMPGPE(n, box, num_components=5, num_pairs=2,
                                                    sigma_positive_only=False),
        "ES": lambda: jpgpe.ES(n, box, num_parents=3, num_offspring=12),
    }


def rewards(source: Array, key, update, size: int):
    """``size`` rewards of one update from the source with index ``source``."""
    k1, k2, k3 = jax.random.split(key, 3)
    cauchy = jax.random.cauchy(k1, (size,))
    signs = jnp.where(jax.random.bernoulli(k2, 0.5, (size,)), 1.0, -1.0)
    alternate = jnp.where((jnp.arange(size) + update) % 2 == 0, 1.0, -1.0)
    u = jax.random.uniform(k3, (size,))
    broken = jnp.where(u < 0.1, jnp.nan, jnp.where(u < 0.15, jnp.inf, -jnp.inf))
    none_finite = update % 10 == 3
    options = [
        100.0 * cauchy,
        1e30 * signs,
        10.0 * jnp.abs(cauchy) * alternate,
        jnp.full((size,), 7.0),
        jnp.where((u < 0.2) | none_finite, broken, cauchy),
        1e25 * update.astype(jnp.float32) + 1e24 * cauchy,
    ]
    return jnp.stack(options)[source]


class Record(NamedTuple):
    """The worst values seen over a run (one per source)."""

    simplex_error: Array   # max over updates of max |Σ_k π_k − 1|
    min_weight: Array      # min π (NaN propagates)
    min_std: Array         # min σ
    min_std_ratio: Array   # min σ'/σ over one update
    all_finite: Array      # every leaf of every state finite
    min_step: Array        # ES: min step size
    max_step: Array        # ES: max step size
    updates: Array


def _finite(tree) -> Array:
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)
                              if jnp.issubdtype(x.dtype, jnp.floating)]))


def _observe(strategy, old, new) -> Record:
    inf = jnp.asarray(jnp.inf, jnp.float32)
    if isinstance(strategy, jpgpe.ES):
        return Record(jnp.float32(0.0), jnp.float32(1.0), inf, inf,
                      _finite((new.parents, new.steps)), new.steps.min(), new.steps.max(),
                      jnp.int32(1))
    w, sd = new.mixture.weights, new.mixture.stds
    return Record(
        simplex_error=jnp.max(jnp.abs(w.sum(0) - 1.0)),
        min_weight=jnp.min(w),
        min_std=jnp.min(sd),
        min_std_ratio=jnp.min(sd / old.mixture.stds),
        # best_reward is −inf until a finite reward is seen, never NaN or +inf
        all_finite=_finite((new.mixture, new.baseline))
        & ~jnp.isnan(new.best_reward) & (new.best_reward < jnp.inf),
        min_step=inf, max_step=-inf, updates=jnp.int32(1),
    )


def _merge(a: Record, b: Record) -> Record:
    return Record(jnp.maximum(a.simplex_error, b.simplex_error),
                  jnp.minimum(a.min_weight, b.min_weight), jnp.minimum(a.min_std, b.min_std),
                  jnp.minimum(a.min_std_ratio, b.min_std_ratio), a.all_finite & b.all_finite,
                  jnp.minimum(a.min_step, b.min_step), jnp.maximum(a.max_step, b.max_step),
                  a.updates + b.updates)


def make_run(strategy, num_updates: int) -> Callable:
    """``run(key) -> Record`` per source (batched over :data:`SOURCES`), compiled once."""
    size = strategy.population_size

    def one(source, key):
        state = strategy.init(jax.random.fold_in(key, 0))
        first = _observe(strategy, state, state)._replace(updates=jnp.int32(0))

        def body(u, carry):
            state, rec = carry
            k = jax.random.fold_in(key, u + 1)
            k_ask, k_reward = jax.random.split(k)
            _, ask = strategy.ask(k_ask, state)
            new = strategy.tell(state, ask, rewards(source, k_reward, u, size))
            return new, _merge(rec, _observe(strategy, state, new))

        return jax.lax.fori_loop(0, num_updates, body, (state, first))[1]

    sources = jnp.arange(len(SOURCES))
    return jax.jit(lambda key: jax.vmap(one, in_axes=(0, None))(sources, key))


def violations(strategy, rec: dict) -> list[str]:
    """What broke, in words (empty: every invariant held)."""
    out = []
    if not rec["all_finite"]:
        out.append("a state leaf became non-finite")
    if isinstance(strategy, jpgpe.ES):
        hp = strategy.default_hyperparams()
        if not (rec["min_step"] >= hp.min_step * (1 - 1e-6) and rec["max_step"] <= hp.max_step * (1 + 1e-6)):
            out.append(f"step sizes left [{hp.min_step}, {hp.max_step}]: "
                       f"[{rec['min_step']}, {rec['max_step']}]")
        return out
    if not rec["simplex_error"] <= 1e-5:
        out.append(f"pi left the simplex: max |sum - 1| = {rec['simplex_error']}")
    if not rec["min_weight"] >= 0:
        out.append(f"negative weight {rec['min_weight']}")
    if not rec["min_std"] > 0:
        out.append(f"sigma not positive: {rec['min_std']}")
    if getattr(strategy, "sigma_positive_only", False):
        bound = 1.0 - float(strategy.default_hyperparams().lr_sigma)
        if not rec["min_std_ratio"] >= bound * (1 - 1e-5):
            out.append(f"one update shrank sigma by {rec['min_std_ratio']} < 1 - lr_sigma = {bound}")
    return out


def check(name: str, strategy, num_updates: int, key) -> dict:
    """Run and judge one strategy on every source; a row per source."""
    run = make_run(strategy, num_updates)
    t0 = time.perf_counter()
    compiled = run.lower(key).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rec = jax.block_until_ready(compiled(key))
    run_s = time.perf_counter() - t0
    rows = []
    for i, source in enumerate(SOURCES):
        r = {f: np.asarray(v)[i].item() for f, v in zip(Record._fields, rec)}
        r["all_finite"] = bool(r["all_finite"])
        rows.append({"strategy": name, "source": source, **r,
                     "violations": violations(strategy, r)})
    return {"rows": rows, "compile_s": compile_s, "run_s": run_s}


def main(argv=None) -> int:
    from benchmarks import common

    p = common.parser(__doc__.split("\n\n")[0])
    p.add_argument("--updates", type=int, default=None, help="updates per run (default 10^6)")
    p.add_argument("--strategies", default=None,
                   help="comma-separated names (default: all of " + ", ".join(strategies()) + ")")
    args = p.parse_args(argv)
    updates = args.updates or (2_000 if args.quick else 1_000_000)
    makers = strategies()
    names = args.strategies.split(",") if args.strategies else list(makers)
    unknown = [n for n in names if n not in makers]
    if unknown:
        p.error(f"unknown strategies {unknown}; choose from {', '.join(makers)}")
    key = jax.random.key(args.seed)
    rows, timing, t_all = [], {}, time.perf_counter()
    for name in names:
        got = check(name, makers[name](), updates, key)
        rows += got["rows"]
        timing[name] = {"compile_s": round(got["compile_s"], 3), "run_s": round(got["run_s"], 3)}
        bad = [r for r in got["rows"] if r["violations"]]
        print(f"{name:20s} {updates} updates x {len(SOURCES)} sources: "
              f"{'OK' if not bad else 'FAILED'}  (compile {got['compile_s']:.1f} s, "
              f"run {got['run_s']:.1f} s)", flush=True)
        for r in bad:
            print(f"    {r['source']}: " + "; ".join(r["violations"]))
    wall = time.perf_counter() - t_all
    failed = sum(bool(r["violations"]) for r in rows)
    print(f"{len(rows) - failed}/{len(rows)} runs kept every invariant; {wall:.0f} s")
    path = common.write_json("check_invariants", {
        "config": {"updates": updates, "sources": list(SOURCES), "strategies": names,
                   "seed": args.seed, "quick": bool(args.quick)},
        "rows": rows, "timing": timing, "wall_s": round(wall, 1), "failed": failed}, args.out)
    print(f"wrote {path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
