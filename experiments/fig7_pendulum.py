"""Fig. 7: SyS-MPGPE vs PGPE on the under-powered pendulum swing-up (paper Sec. III-B).

Two protocols, 10 runs per algorithm each:

* ``paper``: one symmetric pair per update, alpha_mu = 0.05, alpha_sigma = alpha_pi = 0.025
  (the paper's meta-parameters), ``--evaluations`` per run.
* ``big``: the same learning rates with ``--big-pairs`` pairs per update (the gradient estimate
  is the mean over pairs), ``--big-evaluations`` per run.

A run *balances* when its return is at least ``BALANCE_FRACTION`` x T (a quarter of the
episode, 500 of 2000 steps in the zone). Why a quarter: pure spinning visits the zone only
briefly on each turn and scores ~80-200 (the plateau of every random-search histogram,
PENDULUM_NOTES.md), while the best swing-up-and-balance controllers a linear policy can reach
score ~650-1100 (the pole needs >= 4.4 s just to swing up, so about 1550 is a hard ceiling).
The final search centre of every run is also classified by simulating it: ``balancing``
(return >= the threshold), ``spinning`` (>= 2 full turns), or ``other``.

The task is simulated with the analytic twin by default (``--simulator mjx`` for MuJoCo
MJX: same dynamics to 1e-9 rad in float64, 25-90x slower on a 2-core CPU).

    python experiments/fig7_pendulum.py                # full size
    python experiments/fig7_pendulum.py --quick        # seconds
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from experiments import common  # noqa: E402

BALANCE_FRACTION = 0.25
LR = {"lr_mu": 0.05, "lr_sigma": 0.025, "lr_pi": 0.025}


def classify_centers(task, params, threshold):
    """Simulate each run's final search centre: return, turns, and a behaviour label."""
    import jax

    tr = jax.vmap(task._trajectory_jit)(jax.numpy.asarray(params, task.dtype))
    returns = np.asarray(tr["reward"]).sum(axis=1)
    turns = np.abs(np.asarray(tr["qpos"])[:, -1]) / (2 * np.pi)
    labels = np.where(returns >= threshold, "balancing",
                      np.where(turns >= 2, "spinning", "other"))
    return returns, turns, labels


def run_protocol(args, proto, pairs, evaluations, task, meta, key, lr_scale=1.0):
    import jax
    import jpgpe
    from jpgpe.tasks.pendulum import NUM_PARAMS, PENDULUM_INIT_INTERVAL

    threshold = BALANCE_FRACTION * task.num_steps
    lr = {k: v * lr_scale for k, v in LR.items()}
    strategies = {
        "sys_mpgpe": jpgpe.SysMPGPE(NUM_PARAMS, PENDULUM_INIT_INTERVAL, num_components=10,
                                    num_pairs=pairs, **lr),
        "pgpe": jpgpe.PGPE(NUM_PARAMS, PENDULUM_INIT_INTERVAL, num_pairs=pairs,
                           lr_mu=lr["lr_mu"], lr_sigma=lr["lr_sigma"]),
    }
    out, results = {}, {}
    for i, (name, strategy) in enumerate(strategies.items()):
        k = jax.random.fold_in(key, i)
        res, summary = common.run_and_save(
            args, f"{proto}_{name}", strategy, task.rollout, key=k, meta=meta,
            threshold=threshold, evaluations=evaluations,
            extra={"protocol": proto, "num_pairs": pairs, **lr})
        centers = np.asarray(jax.vmap(strategy.center)(res.final_state))
        ret, turns, labels = classify_centers(task, centers, threshold)
        best_ret, _, best_labels = classify_centers(task, np.asarray(res.best_params), threshold)
        reach = summary.get("reach_best_so_far", {}).get("evaluations", {})
        wall = summary["wall_s"]
        evals_total = float(summary["evaluations_per_run"])
        summary.update({
            "final_center_params": centers.tolist(),
            "final_center_return": ret.tolist(),
            "final_center_turns": turns.round(2).tolist(),
            "final_center_label": labels.tolist(),
            "num_balancing_center": int((labels == "balancing").sum()),
            "num_spinning_center": int((labels == "spinning").sum()),
            "num_other_center": int((labels == "other").sum()),
            "best_sample_return_resimulated": best_ret.tolist(),
            "num_balancing_best_sample": int((best_labels == "balancing").sum()),
            # the runs are vmapped in lock-step, so the wall-clock to a given evaluation count
            # is (approximately) that fraction of the whole call's wall-clock
            "wall_s_to_first_balancing_sample_mean": (
                None if reach.get("mean") is None else wall * reach["mean"] / evals_total),
        })
        common.write_json(Path(args.out) / f"{proto}_{name}.json", {**summary, "meta": meta})
        out[name] = summary
        results[name] = res
    return out, results


def main(argv=None):
    parser = common.make_parser("fig7_pendulum", __doc__, runs=10, evaluations=100_000)
    parser.add_argument("--big-pairs", type=common.positive_int, default=None,
                        help="pairs per update of the 'big' protocol (default 1000)")
    parser.add_argument("--big-evaluations", type=common.positive_int, default=None,
                        help="evaluations per run of the 'big' protocol (default 5e5)")
    parser.add_argument("--simulator", choices=("analytic", "mjx"), default="analytic")
    parser.add_argument("--steps", type=common.positive_int, default=None,
                        help="episode length (default 2000)")
    parser.add_argument("--protocols", default="paper,big", help="comma list: paper,big")
    # task variants for the exploration in PENDULUM_NOTES.md (defaults: the fixed task)
    parser.add_argument("--torque-ratio", type=common.positive_float, default=None)
    parser.add_argument("--damping", type=float, default=None)
    parser.add_argument("--velocity-scale", type=common.positive_float, default=1.0)
    parser.add_argument("--big-lr-scale", type=common.positive_float, default=1.0,
                        help="multiply all three learning rates of the 'big' protocol (1)")
    args = common.parse_args(
        parser, argv,
        defaults={"big_pairs": 1000, "big_evaluations": 500_000, "steps": 2000},
        quick={"runs": 3, "evaluations": 400, "big_pairs": 20, "big_evaluations": 800,
               "steps": 200, "log_points": 10})
    import jax
    import mujoco

    from jpgpe.tasks.pendulum import Pendulum

    from jpgpe.tasks.pendulum import DEFAULT_DAMPING, DEFAULT_TORQUE_RATIO

    task = Pendulum(simulator=args.simulator, num_steps=args.steps,
                    torque_ratio=args.torque_ratio or DEFAULT_TORQUE_RATIO,
                    damping=DEFAULT_DAMPING if args.damping is None else args.damping,
                    velocity_scale=args.velocity_scale)
    meta = common.metadata(args, mujoco=mujoco.__version__,
                           task={"torque_ratio": task.torque_ratio, "damping": task.damping,
                                 "num_steps": task.num_steps, "dt": task.dt,
                                 "simulator": task.simulator, "dtype": task.dtype.name,
                                 "velocity_scale": task.velocity_scale},
                           balance_threshold=BALANCE_FRACTION * task.num_steps)
    key = jax.random.key(args.seed)
    protocols = [p for p in args.protocols.split(",") if p]
    sizes = {"paper": (1, args.evaluations), "big": (args.big_pairs, args.big_evaluations)}
    rows, all_summaries = [], {}
    t0 = time.perf_counter()
    for j, proto in enumerate(protocols):
        if proto not in sizes:
            parser.error(f"unknown protocol {proto!r}")
        pairs, evals = sizes[proto]
        summaries, results = run_protocol(
            args, proto, pairs, evals, task, meta, jax.random.fold_in(key, 100 + j),
            lr_scale=args.big_lr_scale if proto == "big" else 1.0)
        all_summaries[proto] = summaries
        labels = {"sys_mpgpe": "SyS-MPGPE", "pgpe": "PGPE"}
        common.plot_curves(
            Path(args.out) / f"fig7_{proto}.png",
            {f"{labels[k]}": v for k, v in results.items()},
            keys=("center_reward", "best_so_far", "mean_reward"),
            title=f"pendulum, {pairs} pair(s)/update", ylabel="return (steps in zone)",
            hline=BALANCE_FRACTION * task.num_steps, hline_label="balancing threshold")
        for name, s in summaries.items():
            reach = s.get("reach_best_so_far", {})
            rows.append({
                "protocol": proto, "algorithm": labels[name], "pairs": pairs,
                "evals/run": s["evaluations_per_run"],
                "centre balancing": f"{s['num_balancing_center']}/{s['runs']}",
                "centre spinning": s["num_spinning_center"],
                "best sample balancing": f"{reach.get('reached')}/{reach.get('runs')}",
                "evals to 1st balancing (mean)": reach.get("evaluations", {}).get("mean"),
                "final centre mean": s["final_center_reward"]["mean"],
                "best mean": s["final_best_so_far"]["mean"], "wall_s": s["wall_s"]})
    common.print_table(rows, title="Fig. 7: balancing vs spinning")
    common.write_json(Path(args.out) / "summary.json",
                      {"rows": rows, "protocols": all_summaries, "meta": meta,
                       "total_wall_s": time.perf_counter() - t0})
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
