"""Compilation of ``optimize``'s programs: one after another, or several at once in threads.

A figure of the reproduction runs several independent ``optimize`` configurations
(algorithms, ES populations, dimensions), each compiling its own segment program. This
lowers the segment programs of ``--configs`` distinct configurations (SyS-MPGPE, PGPE,
MPGPE and (mu,lambda)-ES at ``--dim`` and ``--dim + 1``, ...), then compiles them (a) one after
another and (b) all at once in a thread pool (XLA compiles without holding Python's GIL),
each variant on freshly lowered programs, so neither finds the other's executables.

    python -m benchmarks.bench_compile            # 8 configurations, 200-D, 100 runs
    python -m benchmarks.bench_compile --quick
"""
from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

from benchmarks import common

NAME = "compile"


def lowered_segments(count: int, dim: int, runs: int, offset: int) -> list:
    """``count`` lowered segment programs of distinct configurations (not compiled)."""
    import jax
    import numpy as np

    import jpgpe
    from jpgpe import platforms
    from jpgpe.loop import checks, programs
    from jpgpe.loop.optimize import first_carry
    from jpgpe.tasks.rastrigin import rastrigin

    makers = (lambda n: jpgpe.SysMPGPE(n, (-5.12, 5.12)), lambda n: jpgpe.PGPE(n, (-5.12, 5.12)),
              lambda n: jpgpe.MPGPE(n, (-5.12, 5.12)), lambda n: jpgpe.ES(n, (-5.12, 5.12)))
    out = []
    for i in range(count):
        n = dim + offset + i // len(makers)
        strategy = makers[i % len(makers)](n)
        progs = programs.build(strategy, rastrigin, 1.0, None, runs, 1)
        hp = checks.per_run_hyperparams(strategy, None, runs)
        carry, curves = first_carry(progs, strategy, jax.random.key(0), runs, hp, 200, None, 1.0)
        with platforms.cpu_lowerings():  # as optimize lowers its loop
            out.append(progs.segment.lower(10, False, 10, carry, curves, np.int32(0),
                                           np.full(10, 10, np.int32), np.bool_(False)))
    return out


def compile_all(lowered: list, threads: int) -> float:
    t0 = time.perf_counter()
    if threads <= 1:
        for low in lowered:
            low.compile()
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda low: low.compile(), lowered))
    return time.perf_counter() - t0


def main(argv=None) -> int:
    import os

    p = common.parser(__doc__)
    p.add_argument("--configs", type=int, default=None, help="distinct programs (8; --quick 3)")
    p.add_argument("--dim", type=int, default=None, help="problem size (200; --quick 10)")
    p.add_argument("--runs", type=int, default=None, help="vmapped runs (100; --quick 4)")
    args = p.parse_args(argv)
    count = args.configs or (3 if args.quick else 8)
    dim, runs = args.dim or (10 if args.quick else 200), args.runs or (4 if args.quick else 100)
    sequential = compile_all(lowered_segments(count, dim, runs, 0), 1)
    threaded = compile_all(lowered_segments(count, dim, runs, 1000), count)
    row = {"configs": count, "dim": dim, "runs": runs, "cpu_count": os.cpu_count(),
           "sequential_s": round(sequential, 3), "threads_s": round(threaded, 3),
           "speedup": round(sequential / threaded, 3)}
    print(row)
    path = common.write_json(NAME, {"rows": [row]}, args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
