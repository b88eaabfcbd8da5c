"""How wide are the pendulum's balancing optima? The Gaussian-smoothed return around them.

PGPE-style methods climb J(mu, sigma) = E[R(mu + sigma * eps)], not R. For each task variant
this takes the best random-search vector of ``results/pendulum_explore/summary.json`` (a
balancing optimum) and a spinning point, and estimates at several sigma the smoothed return
(mean over ``--samples`` Gaussian perturbations) and the fraction of perturbations that
still balance (return >= a quarter of the episode). Analytic twin, float64.

    python -m experiments.studies.pendulum_basin
    python -m experiments.studies.pendulum_basin --quick
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments import paper
from experiments.lib import cli, records, tables
from experiments.studies import pendulum_explore

SIGMAS = (1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0)
# a spinning optimum (SyS-MPGPE's final centre on the base task, results/fig7_pendulum_ours)
SPINNING_POINT = (3.0661, -18.2093, 20.2649)
#: the task variants of pendulum_explore whose optima are probed (its summary names them)
VARIANTS = {name: pendulum_explore.VARIANTS[name]
            for name in ("base (r=0.25, b=0.01, T=2000)", "b=0.1", "b=0.5", "r=0.30", "T=4000")}


def main(argv=None):
    parser = cli.make_parser("pendulum_basin", __doc__, module=__spec__.name, runs=1,
                             evaluations=512)
    parser.add_argument("--samples", type=cli.positive_int, default=None,
                        help="perturbations per sigma (default 512)")
    parser.add_argument("--explore", type=Path,
                        default=records.RESULTS_ROOT / "pendulum_explore" / "summary.json")
    args = cli.parse_args(parser, argv, defaults={"samples": 512}, quick={"samples": 8})
    import jax
    import mujoco

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import Pendulum

    explore = json.loads(args.explore.read_text())["variants"] if args.explore.exists() else {}
    rng = np.random.default_rng(args.seed)
    variants = dict(list(VARIANTS.items())[:1]) if args.quick else VARIANTS
    rows, detail = [], {}
    for name, kw in variants.items():
        if args.quick:
            kw = {**kw, "num_steps": 200}
        task = Pendulum(simulator="analytic", dtype=jnp.float64, **kw)
        thr = paper.BALANCE_FRACTION * task.num_steps
        best = explore.get(name, {}).get("top5_weights", [[-0.9435, 2.3649, 2.0499]])[0]
        points = {"balancing optimum": np.array(best), "spinning point": np.array(SPINNING_POINT)}
        detail[name] = {"kwargs": kw, "points": {k: v.tolist() for k, v in points.items()},
                        "sigmas": list(SIGMAS), "curves": {}}
        for label, p in points.items():
            eps = rng.standard_normal((len(SIGMAS), args.samples, 3))
            w = p + np.asarray(SIGMAS)[:, None, None] * eps
            r = np.asarray(task.rollout(w.reshape(-1, 3))).reshape(len(SIGMAS), args.samples)
            detail[name]["curves"][label] = {"mean": r.mean(1).tolist(),
                                             "frac_balancing": (r >= thr).mean(1).tolist()}
            if cli.progress_enabled(args):
                print(f"[basin] {name} / {label} done", flush=True)
            for s, m, f in zip(SIGMAS, r.mean(1), (r >= thr).mean(1)):
                rows.append({"variant": name, "point": label, "sigma": s,
                             "smoothed return": float(m), "frac balancing": float(f)})
    tables.print_table(rows, title="Gaussian-smoothed return around optima (analytic, float64)")
    meta = records.metadata(args, mujoco=mujoco.__version__)
    records.write_json(args.out / "summary.json",
                       {"rows": rows, "variants": detail, "samples": args.samples, "meta": meta})
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
