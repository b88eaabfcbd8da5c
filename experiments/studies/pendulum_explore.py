"""What makes the pendulum solvable: the reward landscape of task variants (analytic twin).

For each variant of the task (torque ratio, damping, episode length, controller input
scaling/origin) this draws N weight vectors uniformly from [-20, 20]^3 and reports the best
return, how many score above a quarter of the episode (a spinning pendulum never does, see
docs/research/pendulum.md), quantiles, and how wide the best optima are: the median
return of 32 perturbations of each of the top 5 vectors at scales 1e-9 (round-off), 1e-3
and 1e-1.
Also the bang-bang energy-pumping reversal count of the variant's torque ratio and damping.

    python -m experiments.studies.pendulum_explore            # 2e5 vectors per variant, float64
    python -m experiments.studies.pendulum_explore --quick    # seconds
"""
from __future__ import annotations

import time

import numpy as np

from experiments import paper
from experiments.lib import cli, records, tables

VARIANTS = {
    "base (r=0.25, b=0.01, T=2000)": {},
    "r=0.20": {"torque_ratio": 0.20},
    "r=0.30": {"torque_ratio": 0.30},
    "r=0.50 (1 reversal)": {"torque_ratio": 0.50},
    "b=0": {"damping": 0.0},
    "b=0.1": {"damping": 0.1},
    "b=0.5": {"damping": 0.5},
    "T=1000": {"num_steps": 1000},
    "T=4000": {"num_steps": 4000},
    "omega x0.1": {"velocity_scale": 0.1},
    "angle x1/pi": {"angle_scale": 1.0 / np.pi},
    "angle from upright": {"angle_origin": "up"},
}
PERTURB_SCALES = (1e-9, 1e-3, 1e-1)


def explore_variant(kwargs, num_samples, num_steps, seed, dtype):
    from jpgpe.tasks.pendulum import Pendulum, energy_pumping_reversals

    kw = {"num_steps": num_steps, **kwargs}
    task = Pendulum(simulator="analytic", dtype=dtype, **kw)
    rng = np.random.default_rng(seed)
    w = rng.uniform(*paper.PENDULUM_INTERVAL, size=(num_samples, 3))
    t0 = time.perf_counter()
    r = np.asarray(task.rollout(w))
    wall = time.perf_counter() - t0
    order = np.argsort(-r)
    top = w[order[:5]]
    basins = {}
    for s in PERTURB_SCALES:
        pert = top[:, None, :] + s * rng.standard_normal((5, 32, 3))
        rp = np.asarray(task.rollout(pert.reshape(-1, 3))).reshape(5, 32)
        basins[f"{s:g}"] = np.median(rp, axis=1).tolist()
    t = task.num_steps
    return {
        "kwargs": kw,
        "reversals_bang_bang": energy_pumping_reversals(task.torque_ratio, task.damping, task.dt),
        "best": float(r.max()),
        "best_fraction": float(r.max() / t),
        "num_above_quarter": int((r > paper.BALANCE_FRACTION * t).sum()),
        "num_above_tenth": int((r > 0.1 * t).sum()),
        "p99": float(np.percentile(r, 99)),
        "p999": float(np.percentile(r, 99.9)),
        "median": float(np.median(r)),
        "top5_weights": top.tolist(),  # full precision: the optima are narrower than 1e-4
        "top5_returns": r[order[:5]].tolist(),
        "top5_median_perturbed": basins,
        "wall_s": round(wall, 2),
    }


def table_row(name: str, res: dict) -> dict:
    b = res["top5_median_perturbed"]
    return {"variant": name, "reversals": res["reversals_bang_bang"],
            "best": res["best"], "best/T": res["best_fraction"],
            ">T/4": res["num_above_quarter"], ">T/10": res["num_above_tenth"],
            "p99": res["p99"], "median": res["median"],
            "top1 med@1e-9": b["1e-09"][0], "top1 med@1e-3": b["0.001"][0],
            "top1 med@0.1": b["0.1"][0]}


def main(argv=None):
    parser = cli.make_parser("pendulum_explore", __doc__, module=__spec__.name, runs=1,
                             evaluations=200_000)
    parser.add_argument("--float32", action="store_true", help="float32 instead of float64")
    parser.add_argument("--steps", type=cli.positive_int, default=None,
                        help="episode length of the variants that do not set it "
                             f"({paper.PENDULUM_STEPS})")
    args = cli.parse_args(parser, argv, quick={"evaluations": 2000, "steps": 300},
                          defaults={"steps": paper.PENDULUM_STEPS})
    import jax
    import jax.numpy as jnp

    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float32 if args.float32 else jnp.float64
    variants = dict(list(VARIANTS.items())[:3]) if args.quick else VARIANTS
    rows, results = [], {}
    for i, (name, kw) in enumerate(variants.items()):
        if cli.progress_enabled(args):
            print(f"[pendulum_explore] {i + 1}/{len(variants)} {name}", flush=True)
        if "num_steps" in kw and args.quick:
            kw = {**kw, "num_steps": max(50, kw["num_steps"] * args.steps
                                         // paper.PENDULUM_STEPS)}
        res = explore_variant(kw, args.evaluations, args.steps, args.seed + i, dtype)
        results[name] = res
        rows.append(table_row(name, res))
    tables.print_table(rows, title="pendulum task variants (uniform [-20,20]^3 samples)")
    import mujoco

    meta = records.metadata(args, dtype=jnp.dtype(dtype).name, mujoco=mujoco.__version__)
    summary = {"rows": rows, "variants": results, "num_samples": args.evaluations,
               "meta": meta}
    records.write_json(args.out / "summary.json", summary)
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
