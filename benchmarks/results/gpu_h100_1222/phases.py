"""Where a short optimize call's time goes on this machine: phases timed with syncs."""
import collections, sys, time
import jax, numpy as np
import jpgpe
import importlib
from jpgpe.loop import driver, results
opt = importlib.import_module("jpgpe.loop.optimize")
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common
E = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
acc = collections.defaultdict(list)
def timed(name, fn):
    def wrapper(*a, **k):
        t = time.perf_counter(); out = fn(*a, **k); jax.block_until_ready(out)
        acc[name].append(time.perf_counter() - t); return out
    return wrapper
orig = dict(first=opt.first_carry, run=driver.run_segments, result=results.make_result)
key = jax.random.key(0)
for name in ("PGPE", "SysMPGPE"):
    s = common.strategy(name, 200)
    c, _ = common.compiled_runs(s, rastrigin, E // 2, 100, key)
    def call(progress=True):
        return jpgpe.optimize(s, rastrigin, key, num_evaluations=E, num_runs=100, progress=progress).best_reward
    for segs in (20, 1):
        driver.SEGMENTS = segs
        call(); call(False)
        tot, totnp, bare = [], [], []
        for _ in range(15):
            t = time.perf_counter(); call(); tot.append(time.perf_counter() - t)
            t = time.perf_counter(); call(False); totnp.append(time.perf_counter() - t)
            t = time.perf_counter(); jax.block_until_ready(c()); bare.append(time.perf_counter() - t)
        opt.first_carry, driver.run_segments, results.make_result = (
            timed("first_carry", orig["first"]), timed("run_segments", orig["run"]), timed("make_result", orig["result"]))
        acc.clear()
        for _ in range(15):
            t = time.perf_counter(); call(); acc["total (synced)"].append(time.perf_counter() - t)
        opt.first_carry, driver.run_segments, results.make_result = orig["first"], orig["run"], orig["result"]
        med = lambda v: 1e3 * np.median(v)
        print(f"{name} E={E} SEGMENTS={segs}: optimize {med(tot):.2f} ms, progress=False {med(totnp):.2f}, bare {med(bare):.2f}; "
              + ", ".join(f"{k} {med(v):.2f}" for k, v in acc.items()), flush=True)
    driver.SEGMENTS = 20
