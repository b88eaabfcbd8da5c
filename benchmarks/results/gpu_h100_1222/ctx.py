"""optimize at E = 2e3 with and without an outer cpu_lowerings context, and with the
threefry swap off; interleaved medians of 11; then a profile of each."""
import cProfile, io, pstats, statistics, sys, time
import jax, numpy as np
import jpgpe
from jpgpe import platforms
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common

s = common.strategy(sys.argv[1], 200)
f = lambda: jax.block_until_ready(jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=2000, num_runs=100, progress=False).best_reward)
saved = platforms.THREEFRY_CPU
def plain(): f()
def held():
    with platforms.cpu_lowerings(): f()
def off():
    platforms.THREEFRY_CPU = None
    try: f()
    finally: platforms.THREEFRY_CPU = saved
cases = {"plain": plain, "inside a held context": held, "swap off": off}
for c in cases.values(): c(); c()
times = {k: [] for k in cases}
for _ in range(11):
    for k, c in cases.items():
        t = time.perf_counter(); c(); times[k].append(time.perf_counter() - t)
for k, v in times.items(): print(f"{k}: {1e3*statistics.median(v):.2f} ms", flush=True)
# a held context around all 11 calls
with platforms.cpu_lowerings():
    v = []
    for _ in range(11):
        t = time.perf_counter(); f(); v.append(time.perf_counter() - t)
print(f"all inside one context: {1e3*statistics.median(v):.2f} ms", flush=True)
for k in ("plain", "swap off"):
    pr = cProfile.Profile(); pr.enable()
    for _ in range(10): cases[k]()
    pr.disable()
    out = io.StringIO(); pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(18)
    print("== profile", k); print("\n".join(l[:150] for l in out.getvalue().splitlines()[:45]))
