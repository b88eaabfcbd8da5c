"""One process of the grid: optimize (unroll 1, 4) and bare (unroll 1, 4), cold and warm,
with a digest of the results; XLA_FLAGS / PYTHONPATH set by the caller."""
import hashlib, json, os, sys, time
import jax, numpy as np
import jpgpe
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common
tag, out = sys.argv[1], sys.argv[2]
evals_list = [int(x) for x in sys.argv[3].split(",")]
names = sys.argv[4].split(",") if len(sys.argv) > 4 else ["PGPE", "SysMPGPE"]
key = jax.random.key(0)
rows = []
for E in evals_list:
    calls, first, digest = {}, {}, {}
    for name in names:
        s = common.strategy(name, 200)
        upd = E // s.population_size
        for u in (1, 4):
            def call(s=s, u=u):
                return jpgpe.optimize(s, rastrigin, key, num_evaluations=E, num_runs=100,
                                      unroll=u).best_reward
            t = time.perf_counter(); r = call(); first[f"{name} optimize u{u}"] = time.perf_counter() - t
            digest[f"{name} optimize u{u}"] = hashlib.sha1(np.asarray(r).tobytes()).hexdigest()[:10]
            calls[f"{name} optimize u{u}"] = call
            t = time.perf_counter()
            c, comp = common.compiled_runs(s, rastrigin, upd, 100, key, u)
            jax.block_until_ready(c()); first[f"{name} bare u{u}"] = time.perf_counter() - t
            calls[f"{name} bare u{u}"] = c
    timed = common.interleaved(calls, 7, warmup=1)
    for k, st in timed.items():
        rows.append(dict(tag=tag, E=E, loop=k, median_ms=1e3 * st["median_s"],
                         first_s=first[k], digest=digest.get(k)))
        print(f"{tag:10s} E={E:<7d} {k:22s} {1e3*st['median_s']:9.2f} ms  cold {first[k]:6.2f} s  {digest.get(k) or ''}", flush=True)
    for name in names:
        b = timed[f"{name} bare u1"]["all_s"]
        for loop in ("optimize u1", "optimize u4", "bare u4"):
            print(f"{tag:10s} E={E:<7d} {name} {loop} / bare u1: {common.paired_ratio(b, timed[f'{name} {loop}']['all_s'])}", flush=True)
json.dump(rows, open(out, "w"), indent=1)
