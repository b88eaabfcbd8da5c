"""Policy search throughput: environment steps per second through ``jpgpe.optimize``.

For each environment and population size, in one process:

* ``optimize``: ``jpgpe.optimize(SysMPGPE(task.num_params, num_pairs=P), task, key,
  num_evaluations=2·P·U, num_runs=1)`` exactly as a user calls it (progress bar and log
  points at their defaults), timed after one warm-up call with the same arguments;
* ``rollouts``: the task alone, ``jit(task)(population, key)`` on a ``(2·P, n)`` population,
  the kernel the loop spends its time in.

Steps/s counts every simulated step of every rollout (``2·P · episodes · episode_length``
per update), whether or not its episode has ended (masked steps are still simulated).
A call of ``optimize`` also evaluates the final search centre apart (one more episode of a
single member, for the last logged centre reward); ``extra_rollouts`` is what a call costs
beyond its updates' rollouts, in units of one population's rollouts.
Environments: the project's pendulum (analytic twin and MJX) through ``jpgpe.rl.pendulum_task``,
and MuJoCo Playground's ``PendulumSwingup``, ``CartpoleSwingup`` and
``CartpoleSwingupSparse`` through ``jpgpe.rl.from_playground`` with ``impl="jax"`` (MJX),
each with ``LinearPolicy``; a Playground environment that does not load is reported as
skipped.

    python -m benchmarks.bench_rl                 # GPU sizes (pairs 512, 4096)
    python -m benchmarks.bench_rl --quick         # CPU smoke sizes
"""
from __future__ import annotations

import statistics
import time

from tools import reporting

from benchmarks import common

NAME = "rl"
PLAYGROUND = ("PendulumSwingup", "CartpoleSwingup", "CartpoleSwingupSparse")


def _tasks(names, episode_length):
    """(name, EnvTask | error text) for each environment asked for."""
    import jpgpe.rl as rl
    from jpgpe.tasks.pendulum import Pendulum

    for name in names:
        try:
            if name.startswith("pendulum-"):
                sim = name.split("-", 1)[1]
                yield name, rl.pendulum_task(Pendulum(simulator=sim, num_steps=episode_length))
            else:
                env = rl.from_playground(name, impl="jax")
                policy = rl.LinearPolicy(rl.check_env(env).obs_size, env.action_size)
                yield name, rl.EnvTask(env, policy, episode_length=episode_length)
        except Exception as err:  # noqa: BLE001 - reported, the others still run
            yield name, f"{type(err).__name__}: {err}"


def _time(call, repeats):
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(call())
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(call())
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def measure(name, task, pairs, updates, repeats) -> dict:
    import jax

    import jpgpe

    key = jax.random.key(0)
    strategy = jpgpe.SysMPGPE(task.num_params, num_pairs=pairs)
    steps = 2 * pairs * task.num_episodes * task.episode_length
    population = jax.random.normal(key, (2 * pairs, task.num_params))
    rollout = jax.jit(task.__call__)
    first_r, roll_s = _time(lambda: rollout(population, key), repeats)

    def run():
        return jpgpe.optimize(strategy, task, key, num_evaluations=2 * pairs * updates,
                              num_runs=1).best_reward

    first_o, opt_s = _time(run, repeats)
    return {"env": name, "pairs": pairs, "population": 2 * pairs, "updates": updates,
            "num_params": task.num_params, "episode_length": task.episode_length,
            "rollouts_first_s": round(first_r, 3), "rollouts_s": roll_s,
            "rollouts_steps_per_s": steps / roll_s,
            "optimize_first_s": round(first_o, 3), "optimize_s": opt_s,
            "optimize_steps_per_s": steps * updates / opt_s,
            "optimize_over_rollouts": (steps * updates / opt_s) / (steps / roll_s),
            "extra_rollouts": opt_s / roll_s - updates}


def main(argv=None) -> int:
    p = common.parser(__doc__)
    p.add_argument("--envs", default="pendulum-analytic,pendulum-mjx," + ",".join(PLAYGROUND))
    p.add_argument("--pairs", default=None, help="comma list (default 512,4096; --quick 4,16)")
    p.add_argument("--updates", type=int, default=None, help="updates per optimize call (20)")
    p.add_argument("--episode-length", type=int, default=None, help="steps (1000; --quick 50)")
    args = p.parse_args(argv)
    pairs = [int(x) for x in (args.pairs or ("4,16" if args.quick else "512,4096")).split(",")]
    updates = args.updates or (2 if args.quick else 20)
    length = args.episode_length or (50 if args.quick else 1000)
    repeats = args.repeats or (1 if args.quick else 3)
    rows, skipped = [], {}
    for name, task in _tasks(args.envs.split(","), length):
        if isinstance(task, str):
            skipped[name] = task
            print(f"# {name}: skipped ({task})", flush=True)
            continue
        for n in pairs:
            rows.append(measure(name, task, n, updates, repeats))
            print(f"# {name} pairs={n}: {rows[-1]['optimize_steps_per_s']:.3g} steps/s "
                  f"through optimize, {rows[-1]['rollouts_steps_per_s']:.3g} rollouts alone",
                  flush=True)
    reporting.print_table(rows, ["env", "pairs", "num_params", "rollouts_steps_per_s",
                                  "optimize_steps_per_s", "optimize_over_rollouts", "extra_rollouts",
                                  "optimize_first_s"])
    path = common.write_json(NAME, {"rows": rows, "skipped": skipped, "config": {
        "pairs": pairs, "updates": updates, "episode_length": length}}, args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
