"""Fig. 7: SyS-MPGPE vs PGPE on the under-powered pendulum swing-up (paper Sec. III-B).

The pendulum is ``--model``'s, a variant of the registered Fig. 7 map
(docs/research/fig7_map.md, defined in ``experiments.paper.PENDULUM_MODELS``):

* ``pybrain`` (default): the original author's PyBrain pendulum -- box pole, Coulomb friction
  0.05 N m, inputs a/pi and omega/20, motor 0.253 N m, 1001 steps. The map reproduced the
  paper's contrast on it (the one variant of 32): final centres balancing SyS-MPGPE K = 10
  26/30, K = 5 21/30, PGPE 0/30.
* ``ours``: the project's pole (1 kg point mass at 1 m, viscous damping 0.01, raw inputs,
  2000 steps), where every method balances 0/30.

SyS-MPGPE has K = 10 components per parameter (``paper.NUM_COMPONENTS``, as in every
figure). The paper gives no K for the pendulum; K = 10 is also the map's best setting on
the PyBrain model (26/30 against K = 5's 21/30, the only other K where the contrast held).

Two protocols, 10 runs per algorithm each; the two algorithms of a protocol run side by
side in one ``jpgpe.optimize_together`` call (each gets the result ``optimize`` gives it):

* ``paper``: one symmetric pair per update, alpha_mu = 0.05, alpha_sigma = alpha_pi = 0.025
  (the paper's meta-parameters), ``--evaluations`` per run.
* ``big``: the same learning rates with ``--big-pairs`` pairs per update (the gradient estimate
  is the mean over pairs), ``--big-evaluations`` per run.

A run *balances* when its return is at least ``experiments.paper.BALANCE_FRACTION`` x T (a
quarter of the episode, e.g. 500 of 2000 steps in the zone). Why a quarter: pure spinning
visits the zone only briefly on each turn and scores far less, while the best
swing-up-and-balance controllers a linear policy can reach score well above it
(docs/research/pendulum.md). The final search centre of every run is also classified
by simulating it: ``balancing`` (return >= the threshold), ``spinning`` (>= 2 full turns),
or ``other``.

The task is simulated with the analytic twin by default (``--simulator mjx`` for MuJoCo
MJX: the same dynamics, much slower on a CPU). ``--steps``, ``--torque-ratio``,
``--damping`` and ``--velocity-scale`` change the model's own values.

Writes to --out: ``<protocol>_<algorithm>.{npz,csv,json}``, ``fig7_<protocol>.png``,
``summary.json`` and ``manifest.json`` (the model in ``meta.task.model``).

    python -m experiments.figures.fig7_pendulum                # full size, PyBrain model
    python -m experiments.figures.fig7_pendulum --model ours   # full size, our pole
    python -m experiments.figures.fig7_pendulum --quick        # seconds
"""
from __future__ import annotations

import time

import numpy as np

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, pendulum_model, plots, records, runs, tables

EXPERIMENT = "fig7_pendulum"
FIGURE = paper.FIGURES["fig7"]
#: the algorithms in the order of their keys (run set i of a protocol uses fold_in(key, i))
ALGORITHMS = ("SysMPGPE", "PGPE")
PROTOCOLS = ("paper", "big")


def build_parser():
    o = FIGURE.options
    p = cli.figure_parser(FIGURE, EXPERIMENT, __doc__, module=__spec__.name)
    p.add_argument("--big-pairs", type=cli.positive_int, default=None,
                   help=f"pairs per update of the 'big' protocol (default {o['big_pairs']})")
    p.add_argument("--big-evaluations", type=cli.positive_int, default=None,
                   help=f"evaluations per run of the 'big' protocol "
                        f"(default {o['big_evaluations']:g})")
    pendulum_model.add_options(p)
    p.add_argument("--protocols", default=",".join(PROTOCOLS),
                   help=f"comma list: {','.join(PROTOCOLS)}")
    # task variants for the exploration in docs/research/pendulum.md (defaults: the model's)
    p.add_argument("--torque-ratio", type=cli.positive_float, default=None)
    p.add_argument("--velocity-scale", type=cli.positive_float, default=None)
    p.add_argument("--big-lr-scale", type=cli.positive_float, default=1.0,
                   help="multiply all three learning rates of the 'big' protocol (1)")
    return p


def classify_centers(task, params, threshold):
    """Simulate each run's final search centre: return, turns, and a behaviour label."""
    tr = task.trajectories(np.asarray(params))
    returns = np.asarray(tr["reward"]).sum(axis=1)
    turns = np.abs(np.asarray(tr["qpos"])[:, -1]) / (2 * np.pi)
    labels = np.where(returns >= threshold, "balancing",
                      np.where(turns >= 2, "spinning", "other"))
    return returns, turns, labels


def centre_fields(task, strategy, res, summary, threshold) -> dict:
    """The summary fields of the final centres' and best samples' re-simulation."""
    import jax

    centers = np.asarray(jax.vmap(strategy.center)(res.final_state))
    ret, turns, labels = classify_centers(task, centers, threshold)
    best_ret, _, best_labels = classify_centers(task, np.asarray(res.best_params), threshold)
    reach = summary.get("reach_best_so_far", {}).get("evaluations", {})
    wall, evals_total = summary["wall_s"], float(summary["evaluations_per_run"])
    return {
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
    }


def run_protocol(args, proto, pairs, evaluations, task, meta, key, lr_scale=1.0):
    """Both algorithms under one protocol: name -> summary, and name -> result."""
    import jax

    threshold = paper.BALANCE_FRACTION * task.num_steps
    lr = {k: v * lr_scale for k, v in paper.FIG7_RATES.items()}
    strategies = [FIGURE.strategy(name, num_pairs=pairs, **lr) for name in ALGORITHMS]
    stems = [f"{proto}_{presets.slug(name)}" for name in ALGORITHMS]
    done = runs.run_together_and_save(
        args, stems, strategies, task.rollout, meta=meta, threshold=threshold,
        keys=[jax.random.fold_in(key, i) for i in range(len(ALGORITHMS))],
        evaluations=evaluations, extras=[{"protocol": proto, "num_pairs": pairs, **lr}] * 2)
    out, results = {}, {}
    for name, stem, strategy, (res, summary) in zip(ALGORITHMS, stems, strategies, done):
        summary.update(centre_fields(task, strategy, res, summary, threshold))
        records.write_json(args.out / f"{stem}.json", {**summary, "meta": meta})
        out[name], results[name] = summary, res
    return out, results


def table_row(proto, name, pairs, s) -> dict:
    reach = s.get("reach_best_so_far", {})
    return {"protocol": proto, "algorithm": presets.label(name), "pairs": pairs,
            "evals/run": s["evaluations_per_run"],
            "centre balancing": f"{s['num_balancing_center']}/{s['runs']}",
            "centre spinning": s["num_spinning_center"],
            "best sample balancing": f"{reach.get('reached')}/{reach.get('runs')}",
            "evals to 1st balancing (mean)": reach.get("evaluations", {}).get("mean"),
            "final centre mean": s["final_center_reward"]["mean"],
            "best mean": s["final_best_so_far"]["mean"], "wall_s": s["wall_s"]}


def make_task(args):
    """The pendulum of the command line, and the metadata record describing it."""
    import mujoco

    task = pendulum_model.task(args, torque_ratio=args.torque_ratio,
                               velocity_scale=args.velocity_scale)
    meta = records.metadata(args, mujoco=mujoco.__version__,
                            task=pendulum_model.record(args, task),
                            balance_threshold=paper.BALANCE_FRACTION * task.num_steps)
    return task, meta


def main(argv=None):
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(FIGURE.options), quick=FIGURE.quick)
    protocols = [p for p in args.protocols.split(",") if p]
    bad = [p for p in protocols if p not in PROTOCOLS]
    if bad or not protocols:
        parser.error(f"--protocols: unknown {bad or args.protocols!r}; "
                     f"choose from {', '.join(PROTOCOLS)}")
    import jax

    task, meta = make_task(args)
    key = jax.random.key(args.seed)
    sizes = {"paper": (1, args.evaluations), "big": (args.big_pairs, args.big_evaluations)}
    rows, all_summaries = [], {}
    t0 = time.perf_counter()
    for j, proto in enumerate(protocols):
        pairs, evals = sizes[proto]
        summaries, results = run_protocol(
            args, proto, pairs, evals, task, meta, jax.random.fold_in(key, 100 + j),
            lr_scale=args.big_lr_scale if proto == "big" else 1.0)
        all_summaries[proto] = {presets.slug(k): v for k, v in summaries.items()}
        plots.plot_curves(
            args.out / f"fig7_{proto}.png",
            {presets.label(k): v for k, v in results.items()},
            keys=("center_reward", "best_so_far", "mean_reward"),
            title=f"pendulum ({args.model} model), {pairs} pair(s)/update",
            ylabel="return (steps in zone)",
            hline=paper.BALANCE_FRACTION * task.num_steps, hline_label="balancing threshold")
        rows += [table_row(proto, name, pairs, s) for name, s in summaries.items()]
    tables.print_table(rows, title="Fig. 7: balancing vs spinning")
    records.write_json(args.out / "summary.json",
                       {"rows": rows, "protocols": all_summaries, "meta": meta,
                        "total_wall_s": time.perf_counter() - t0})
    records.write_manifest(args.out, meta, figure=FIGURE.name, experiment=EXPERIMENT,
                           model=args.model)
    return {"experiment": EXPERIMENT, "rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
