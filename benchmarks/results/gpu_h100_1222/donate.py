"""Where a segment's host cost goes: optimize's segments dispatched by the driver, and by a
plain loop with the carry donated or not and the per-segment arguments on the device or
not (E = 2e3 and 2e4, 100 runs, 200-D Rastrigin; medians of interleaved repeats)."""
import functools, json, statistics, sys, time
import jax, numpy as np
import jpgpe
from jpgpe import platforms
from jpgpe.loop import checks, driver, programs
from jpgpe.loop.optimize import first_carry
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common

orig_jit = programs.jit
def donating_jit(fn, **kw):
    if kw.get("static_argnums") == (0, 1, 2):
        kw["donate_argnums"] = (3, 4)
    return orig_jit(fn, **kw)

rows = []
platforms.cpu_lowerings().__enter__()
for name in sys.argv[1].split(","):
    for evals in (2000, 20000):
        s, runs = common.strategy(name, 200), 100
        sched = checks.schedule(evals // s.population_size, 200)
        size = driver.segment_size(len(sched))
        starts = list(range(0, len(sched), size))
        hp = checks.per_run_hyperparams(s, None, runs)
        host_args = [(np.int32(st), np.asarray(sched[st:st + size], np.int32),
                      np.bool_(st + size == len(sched))) for st in starts]
        dev_args = [tuple(jax.device_put(a) for a in args) for args in host_args]
        calls = {}
        for donate in (False, True):
            programs._cached.cache_clear()
            programs.jit = donating_jit if donate else orig_jit
            progs = programs.programs(s, rastrigin, 1.0, None, runs, 1)
            seg = functools.partial(progs.segment, *checks.chunk_shape(sched), size)
            for on_dev in (False, True):
                def call(progs=progs, seg=seg, args=dev_args if on_dev else host_args):
                    carry, curves = first_carry(progs, s, jax.random.key(0), runs, hp,
                                                len(sched), None, 1.0)
                    for a in args:
                        carry, curves = seg(carry, curves, *a)
                    return carry.best_reward
                calls[f"loop donate={donate} device_args={on_dev}"] = call
            if not donate:
                def drv(progs=progs, seg=seg):
                    carry, curves = first_carry(progs, s, jax.random.key(0), runs, hp,
                                                len(sched), None, 1.0)
                    carry, _, _ = driver.run_segments(seg, carry, curves, sched, size, 0,
                                                      lambda _: False)
                    return carry.best_reward
                calls["driver"] = drv
        programs.jit = orig_jit
        programs._cached.cache_clear()
        calls["optimize progress=False"] = lambda: jpgpe.optimize(
            s, rastrigin, jax.random.key(0), num_evaluations=evals, num_runs=runs,
            progress=False).best_reward
        calls["optimize"] = lambda: jpgpe.optimize(
            s, rastrigin, jax.random.key(0), num_evaluations=evals, num_runs=runs).best_reward
        digests = {k: float(np.asarray(jax.block_until_ready(c())).sum()) for k, c in calls.items()}
        times = {k: [] for k in calls}
        for _ in range(9):
            for k, c in calls.items():
                t = time.perf_counter(); jax.block_until_ready(c()); times[k].append(time.perf_counter() - t)
        for k in calls:
            row = dict(strategy=name, evals=evals, variant=k, ms=1e3 * statistics.median(times[k]),
                       digest=digests[k])
            print(json.dumps(row), flush=True)
            rows.append(row)
json.dump(rows, open(sys.argv[2], "w"), indent=1)
