"""Throughput with many samples per update: one run, P symmetric pairs, n parameters.

Sweeps pairs per update P ∈ {10, 100, 1000, 10⁴} and dimensions n ∈ {20, 200, 2000} for
PGPE and SyS-MPGPE (K = 10, Fig. 2's step sizes) on Rastrigin (one run, no vmap over runs:
the batch is the population). Every timing is the bare compiled step loop
(:func:`jpgpe.loop.steps.bare_loop`) of U updates (U chosen so a
timing does about ``--work`` population elements, 5 ≤ U ≤ 2000); medians of interleaved
repeats (PGPE, SyS-MPGPE, PGPE, ...) per configuration.

Achieved memory bandwidth. Per update the loop must at least move these (P, n) arrays
(float32 or int32: 4 bytes an element), each written once and read once by each consumer:

  PGPE       noise z (write + read), ε = σz (write + read by tell), population μ ± ε
             (write 2Pn, read 2Pn by the fitness): 8 + 8 + 16 = 32·P·n bytes
  SyS-MPGPE  the above, plus the uniforms of the component choice (write + read, 8·P·n),
             the chosen components (int32: write, read by the gather and by tell, 12·P·n)
             and the chosen σ (write + read, 8·P·n): 60·P·n bytes

The (K, n) state (a few times K·n elements) is left out: it is small when P ≫ K. A
(P, K, n) intermediate, if the compiled program materialises one, is not counted either
(it is the kind of traffic an optimisation removes). "achieved GB/s" = model bytes / time
per update; "of copy" = that over the device's measured copy bandwidth (``y = x + 1`` on a
256 MiB float32 array, 16 MiB with --quick, read + write bytes / time). A low fraction means the step is bound
by something else: arithmetic (RNG, cos), launches or per-op overheads.

Random-number ceiling. On a CPU the step is bound by generating random numbers (threefry
and erfinv cost far more per element than moving it), so each configuration also times the
draws of one update alone (same shapes, same calls, in a scan of the same length):
"of draw rate" = time of the draws / time of the whole update, i.e. the fraction of the
device's random-number rate the strategy achieves.

    python -m benchmarks.bench_large_batch [--quick] [--pairs 10,100] [--dims 20,200] [--out PATH]
"""
from __future__ import annotations

from tools import reporting

from benchmarks import common

BYTES_PER_PN = {"PGPE": 32, "SysMPGPE": 60}


def copy_bandwidth(repeats: int, elements: int = 1 << 26) -> dict:
    """Read + write bytes per second of ``y = x + 1`` on a large float32 array."""
    import jax
    import jax.numpy as jnp

    inner = 10
    x = jnp.ones((elements,), jnp.float32)

    def many(x):
        return jax.lax.fori_loop(0, inner, lambda i, y: y + 1.0, x)

    f, _ = common.compile_jit(many, x)
    st = common.interleaved({"copy": lambda: f(x)}, repeats)["copy"]
    moved = 2 * 4 * elements * inner
    return {"elements": elements, "bytes_per_call": moved, **st,
            "GB_per_s": moved / st["median_s"] / 1e9}


def draws_scan(name: str, P: int, n: int, updates: int):
    """The random numbers one update of ``name`` draws, alone, ``updates`` times in a scan:
    PGPE one normal per pair and parameter, SyS-MPGPE a uniform (component) and a normal
    (``distributions._uniforms_and_normals``, the call its ``ask`` makes)."""
    import jax
    import jax.numpy as jnp

    from jpgpe import distributions as dist

    def draw(k):
        if name == "PGPE":
            return jax.random.normal(k, (P, n))
        u, z = dist._uniforms_and_normals(k, (P, n), jnp.float32)
        return u + z

    def run(key):
        def body(c, _):
            acc, key = c
            key, k = jax.random.split(key)
            return (acc + draw(k)[0, 0], key), None
        return jax.lax.scan(body, (jnp.zeros(()), key), None, length=updates)[0][0]

    return run


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--pairs", default=None, help="comma list (default 10,100,1000,10000)")
    p.add_argument("--dims", default=None, help="comma list (default 20,200,2000)")
    p.add_argument("--work", type=float, default=None,
                   help="population elements (pop·n·updates) per timing (default 2e8; --quick 1e7)")
    p.add_argument("--strategies", default="PGPE,SysMPGPE")
    p.add_argument("--copy-elements", type=int, default=None,
                   help="float32 elements of the copy-bandwidth array (2^26; --quick 2^22)")
    args = p.parse_args(argv)
    pairs = [int(x) for x in (args.pairs or ("10,100" if args.quick else "10,100,1000,10000")).split(",")]
    dims = [int(x) for x in (args.dims or ("20,200" if args.quick else "20,200,2000")).split(",")]
    work = args.work or (1e7 if args.quick else 2e8)
    repeats = args.repeats or (2 if args.quick else 3)

    import jax

    from jpgpe.tasks.rastrigin import rastrigin

    key = jax.random.key(args.seed)
    names = [s for s in args.strategies.split(",") if s in BYTES_PER_PN]
    print(f"# large batch: one run, pairs {pairs}, dims {dims}, ~{work:.0e} elements per timing, "
          f"{repeats} interleaved repeats (median)")
    print("#", common.describe_machine(), flush=True)
    bw = copy_bandwidth(max(repeats, 3), args.copy_elements or (1 << 22 if args.quick else 1 << 26))
    print(f"copy bandwidth (y = x + 1, {4 * bw['elements'] / 2**20:g} MiB f32, read + write): "
          f"{bw['GB_per_s']:.1f} GB/s", flush=True)

    rows = []
    for n in dims:
        for P in pairs:
            pop_n = 2 * P * n
            updates = int(min(2000, max(5, work // pop_n)))
            calls, info = {}, {}
            for i, name in enumerate(names):
                s = common.strategy(name, n, num_pairs=P)
                k = jax.random.fold_in(key, 1000 * i + P + n)
                try:
                    calls[name], info[name] = common.compiled_runs(s, rastrigin, updates, 1, k)
                except Exception as e:  # noqa: BLE001 - e.g. out of memory on a small device
                    print(f"  {name} n={n} P={P}: not run ({type(e).__name__}: {str(e)[:200]})")
                    continue
                g, _ = common.compile_jit(draws_scan(name, P, n, updates), k)
                calls[f"{name} draws"] = (lambda g=g, k=k: g(k))
            try:
                timed = common.interleaved(calls, repeats)
            except Exception as e:  # noqa: BLE001
                print(f"  n={n} P={P}: failed ({type(e).__name__}: {str(e)[:200]})")
                continue
            for name, st in timed.items():
                if name.endswith(" draws"):
                    continue
                draws = timed[f"{name} draws"]
                per_update = st["median_s"] / updates
                model_bytes = BYTES_PER_PN[name] * P * n
                gbs = model_bytes / per_update / 1e9
                rows.append({"strategy": name, "dim": n, "pairs": P, "population": 2 * P,
                             "updates": updates, "compile_s": info[name], **st,
                             "us_per_update": 1e6 * per_update,
                             "evals_per_s": 2 * P / per_update,
                             "model_bytes_per_update": model_bytes,
                             "achieved_GB_per_s": gbs, "fraction_of_copy_bw": gbs / bw["GB_per_s"],
                             "draws_us_per_update": 1e6 * draws["median_s"] / updates,
                             "fraction_of_draw_rate": draws["median_s"] / st["median_s"]})
            done = [r for r in rows if r["dim"] == n and r["pairs"] == P]
            print(f"  n={n:5d} P={P:6d}: " + ", ".join(
                f"{r['strategy']} {r['evals_per_s']:.3g} evals/s" for r in done), flush=True)
    reporting.print_table(rows, ["strategy", "dim", "pairs", "updates", "compile_s", "us_per_update",
                                 "evals_per_s", "achieved_GB_per_s", "fraction_of_copy_bw",
                                 "draws_us_per_update", "fraction_of_draw_rate"], align="right")
    path = common.write_json("large_batch", {
        "config": {"pairs": pairs, "dims": dims, "work_elements_per_timing": work,
                   "repeats": repeats, "quick": args.quick, "num_runs": 1,
                   "bytes_model_per_pair_param": BYTES_PER_PN},
        "copy_bandwidth": bw, "rows": rows}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
