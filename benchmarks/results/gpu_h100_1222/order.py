"""optimize at E = 2e3 timed alone and interleaved with other programs (medians of 9)."""
import json, statistics, sys, time
import jax, numpy as np
import jpgpe
from jpgpe.tasks.rastrigin import rastrigin
from benchmarks import common, bench_evosax

rows = []
for name in sys.argv[1].split(","):
    evals, runs = 2000, 100
    s = common.strategy(name, 200)
    key = jax.random.key(0)
    opt = lambda p=True: jpgpe.optimize(s, rastrigin, key, num_evaluations=evals, num_runs=runs, progress=p).best_reward
    bare, _ = common.compiled_runs(s, rastrigin, evals // s.population_size, runs, key)
    evo, _ = bench_evosax.evosax_runs(200, evals // 2, rastrigin, runs, key)
    for f in (opt, lambda: opt(False), bare, evo):
        jax.block_until_ready(f())
    def timed(seq, reps=9):
        out = {k: [] for k, _ in seq}
        for _ in range(reps):
            for k, f in seq:
                t = time.perf_counter(); jax.block_until_ready(f()); out[k].append(time.perf_counter() - t)
        return {k: round(1e3 * statistics.median(v), 2) for k, v in out.items()}
    for label, seq in [("alone", [("optimize", opt)]),
                       ("alone progress=False", [("optimize", lambda: opt(False))]),
                       ("with bare", [("bare", bare), ("optimize", opt)]),
                       ("with evosax", [("evosax", evo), ("optimize", opt)]),
                       ("with bare+evosax", [("optimize", opt), ("bare", bare), ("evosax", evo)]),
                       ("alone again", [("optimize", opt)]),
                       ("bare alone", [("bare", bare)])]:
        row = dict(strategy=name, case=label, **timed(seq))
        print(json.dumps(row), flush=True); rows.append(row)
json.dump(rows, open(sys.argv[2], "w"), indent=1)
