"""Swing-up and balance of one controller: angle, angular velocity and torque over time.

By default the known balancing controller of tests/test_pendulum.py (found by random search
with the analytic twin), simulated with both MJX and the analytic twin; ``--weights`` takes
any other (w0,w1,w2), ``--from-fig7 DIR`` the best balancing final search centre of a Fig. 7
result folder.

    python -m experiments.studies.pendulum_swingup
    python -m experiments.studies.pendulum_swingup --from-fig7 results/fig7_pendulum
    python -m experiments.studies.pendulum_swingup --quick
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments import paper
from experiments.lib import cli, pendulum_model, plots, records, tables

KNOWN_BALANCING = (-1.3669, 15.7276, 10.948)
KNOWN_SPINNING = (1.0, 0.0, 20.0)


def _weights_from_fig7(folder: Path):
    """The best final centre of a Fig. 7 folder, and that folder's task settings."""
    best, src = None, None
    for f in sorted(folder.glob("*_*.json")):
        if f.name == "summary.json":
            continue
        s = json.loads(f.read_text())
        for p, r in zip(s.get("final_center_params", []), s.get("final_center_return", [])):
            if best is None or r > best[1]:
                best, src = (p, r), f.name
    if best is None:
        raise SystemExit(f"no final_center_params in {folder}")
    task = json.loads((folder / "summary.json").read_text())["meta"]["task"]
    task_kw = {k: v for k, v in pendulum_model.settings(task).items() if k != "num_steps"}
    return (tuple(best[0]), f"best final centre in {folder}/{src} (return {best[1]:g})",
            task_kw)


def build_parser():
    parser = cli.make_parser("pendulum_swingup", __doc__, module=__spec__.name, runs=1,
                             evaluations=1)
    parser.add_argument("--weights", type=str, default=None,
                        help="comma-separated w0,w1,w2 (default: the known balancing controller)")
    parser.add_argument("--from-fig7", type=Path, default=None,
                        help="a Fig. 7 result folder: its best balancing final search centre")
    parser.add_argument("--steps", type=cli.positive_int, default=None,
                        help=f"episode length (default {paper.PENDULUM_STEPS})")
    parser.add_argument("--float64", action="store_true")
    parser.add_argument("--damping", type=float, default=None,
                        help="joint damping (default the task's, or the --from-fig7 folder's)")
    return parser


def controller(args, parser) -> tuple[tuple, str, dict]:
    """The weights to simulate, where they come from, and the task settings they need."""
    task_kw = {}
    if args.from_fig7 is not None:
        w, source, task_kw = _weights_from_fig7(args.from_fig7)
    elif args.weights:
        w = tuple(float(x) for x in args.weights.split(","))
        if len(w) != 3:
            parser.error("--weights needs 3 numbers")
        source = "--weights"
    else:
        w, source = KNOWN_BALANCING, "known balancing controller (tests/test_pendulum.py)"
    if args.damping is not None:
        task_kw["damping"] = args.damping
    return w, source, task_kw


def simulate(w, steps: int, dtype, task_kw: dict):
    """The controller's episode with MJX and with the twin: trajectories, table rows, task."""
    from jpgpe.tasks.pendulum import Pendulum

    trajs, rows = {}, []
    for sim in ("mjx", "analytic"):
        task = Pendulum(simulator=sim, num_steps=steps, dtype=dtype, **task_kw)
        tr = {k: np.asarray(v) for k, v in task.trajectory(np.array(w)).items()}
        trajs[sim] = tr
        rew = tr["reward"]
        first = int(np.argmax(rew > 0)) if rew.any() else None
        rows.append({"simulator": sim, "return": float(rew.sum()),
                     "first_in_zone_s": None if first is None else float(tr["time"][first]),
                     "turns": float(abs(tr["qpos"][-1]) / (2 * np.pi)),
                     "max_abs_torque": float(np.abs(tr["torque"]).max())})
    return trajs, rows, task


def plot_swingup(path, trajs, title: str) -> None:
    """Angle (with the reward zone), angular velocity and torque over time, per simulator."""
    from jpgpe.tasks.pendulum import REWARD_ZONE

    plt = plots.pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), dpi=110, sharex=True)
    styles = {"mjx": dict(lw=1.0), "analytic": dict(lw=0.8, ls="--")}
    for sim, tr in trajs.items():
        axes[0].plot(tr["time"], tr["angle"], label=sim, **styles[sim])
        axes[1].plot(tr["time"], tr["omega"], **styles[sim])
        axes[2].plot(tr["time"], tr["torque"], **styles[sim])
    for y in (np.pi - REWARD_ZONE, -np.pi + REWARD_ZONE):
        axes[0].axhline(y, color="r", lw=0.6, ls=":")
    axes[0].axhspan(np.pi - REWARD_ZONE, np.pi, color="r", alpha=0.1, label="reward zone")
    axes[0].axhspan(-np.pi, -np.pi + REWARD_ZONE, color="r", alpha=0.1)
    axes[0].set_ylabel("angle (rad, 0 = down)")
    axes[1].set_ylabel("omega (rad/s)")
    axes[2].set_ylabel("torque (N m)")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].set_title(title, fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def main(argv=None):
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults={"steps": paper.PENDULUM_STEPS},
                          quick={"steps": 300})
    import jax
    import jax.numpy as jnp
    import mujoco

    if args.float64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if args.float64 else jnp.float32
    w, source, task_kw = controller(args, parser)
    trajs, rows, task = simulate(w, args.steps, dtype, task_kw)
    tables.print_table(rows, title=f"controller {w} ({source})")
    meta = records.metadata(args, mujoco=mujoco.__version__, dtype=jnp.dtype(dtype).name)
    np.savez_compressed(args.out / "trajectory.npz",
                        **{f"{sim}_{k}": v.astype(np.float32) for sim, tr in trajs.items()
                           for k, v in tr.items()})
    records.write_json(args.out / "summary.json",
                       {"weights": list(w), "source": source, "task": task_kw, "rows": rows,
                        "meta": meta})
    ret = ", ".join(f"{r['simulator']} {r['return']:g}" for r in rows)
    plot_swingup(args.out / "swingup.png", trajs,
                 f"w = {tuple(round(x, 4) for x in w)}, damping {task.damping:g}: "
                 f"return {ret} ({jnp.dtype(dtype).name})")
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
