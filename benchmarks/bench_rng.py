"""The cost of the noise: PRNG implementations and normal generators, per update.

The paper protocol draws one ``(1, n)`` normal vector per run per update (n = 200, 100
vmapped runs). Timed here in the shape the strategies use it (a ``lax.scan`` over updates,
``vmap`` over runs): JAX's PRNG implementations (``threefry2x32``, ``rbg``,
``unsafe_rbg``) and, for each, three ways to the numbers: ``jax.random.normal`` (inverse
CDF), Box-Muller from raw bits, and the raw bits alone (the floor of any generator).

    python -m benchmarks.bench_rng [--quick]
"""
from __future__ import annotations

import time

import numpy as np

from tools import reporting

from benchmarks import common

IMPLS = ("threefry2x32", "rbg", "unsafe_rbg")
METHODS = ("normal", "box_muller", "bits")


def draw(method: str, key, n: int):
    """One ``(1, n)`` draw of ``method`` (bits are converted to floats only)."""
    import jax
    import jax.numpy as jnp

    if method == "normal":
        return jax.random.normal(key, (1, n))
    if method == "box_muller":
        bits = jax.random.bits(key, (2, n // 2), jnp.uint32)
        u = ((bits >> 9) | jnp.uint32(0x3F800000)).view(jnp.float32) - 1.0  # [0, 1)
        r, t = jnp.sqrt(-2.0 * jnp.log1p(-u[0])), 2 * jnp.pi * u[1]
        return jnp.concatenate([r * jnp.cos(t), r * jnp.sin(t)])[None]
    return jax.random.bits(key, (1, n), jnp.uint32).astype(jnp.float32)


def timed(impl: str, method: str, runs: int, n: int, updates: int, repeats: int) -> float:
    """Median µs per update of all runs."""
    import jax

    def one_run(key):
        def body(carry, _):
            key, acc = carry
            key, sub = jax.random.split(key)
            return (key, acc + draw(method, sub, n).sum()), None
        return jax.lax.scan(body, (key, 0.0), None, length=updates)[0][1]

    fn = jax.jit(jax.vmap(one_run))
    keys = jax.random.split(jax.random.key(0, impl=impl), runs)
    common.block(fn(keys))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        common.block(fn(keys))
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times)) / updates


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--dim", type=int, default=200)
    args = p.parse_args(argv)
    updates = 200 if args.quick else 2000
    repeats = args.repeats or (2 if args.quick else 5)
    print("#", common.describe_machine(), flush=True)
    rows = [{"impl": impl, "method": m,
             "us_per_update": timed(impl, m, args.runs, args.dim, updates, repeats)}
            for impl in IMPLS for m in METHODS]
    base = rows[0]["us_per_update"]
    for r in rows:
        r["vs_threefry_normal"] = r["us_per_update"] / base
    reporting.print_table(rows, ["impl", "method", "us_per_update", "vs_threefry_normal"],
                          align="right")
    path = common.write_json("rng", {"config": {"runs": args.runs, "dim": args.dim,
                                                "updates": updates, "repeats": repeats},
                                     "rows": rows}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
