"""Does optimize (E = 2e3) get faster after a plain segment loop has run in the process?"""
import functools, statistics, sys, time
import jax, numpy as np
import jpgpe
from jpgpe.loop import checks, driver, programs
from jpgpe.loop.optimize import first_carry
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common

s, runs, evals = common.strategy(sys.argv[1], 200), 100, 2000
opt = lambda: jax.block_until_ready(jpgpe.optimize(s, rastrigin, jax.random.key(0), num_evaluations=evals, num_runs=runs, progress=False).best_reward)
sched = checks.schedule(evals // s.population_size, 200)
size = driver.segment_size(len(sched))
hp = checks.per_run_hyperparams(s, None, runs)
def med(fns, n=9):
    t = {k: [] for k in fns}
    for _ in range(n):
        for k, f in fns.items():
            a = time.perf_counter(); f(); t[k].append(time.perf_counter() - a)
    return {k: round(1e3 * statistics.median(v), 2) for k, v in t.items()}
opt(); print("1 optimize alone", med({"opt": opt}), flush=True)
progs = programs.programs(s, rastrigin, 1.0, None, runs, 1)  # optimize's own (cached)
seg = functools.partial(progs.segment, *checks.chunk_shape(sched), size)
args = [(np.int32(st), np.asarray(sched[st:st + size], np.int32), np.bool_(st + size == len(sched))) for st in range(0, len(sched), size)]
def loop():
    carry, curves = first_carry(progs, s, jax.random.key(0), runs, hp, len(sched), None, 1.0)
    for a in args:
        carry, curves = seg(carry, curves, *a)
    jax.block_until_ready(carry.best_reward)
loop(); print("2 loop alone", med({"loop": loop}), flush=True)
print("3 optimize alone", med({"opt": opt}), flush=True)
print("4 interleaved", med({"loop": loop, "opt": opt}), flush=True)
print("5 optimize alone", med({"opt": opt}), flush=True)
print("6 loop, then optimize, 20 ms apart", med({"loop": loop, "sleep": lambda: time.sleep(0.02), "opt": opt}), flush=True)
