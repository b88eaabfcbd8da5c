"""Fig. 8: the pendulum's return over a 2-D slice (angle weight x bias weight, w_omega = 25).

One batched rollout of a dense grid (``--grid`` x ``--grid`` controllers). The image shows
the sharp, sparse balancing optima (return >= a quarter of the episode, circled) and the
broad spinning plateau with its smooth gradients (right panel: colour scale clipped to the
spinning range). By the bias mirror symmetry the picture is symmetric about bias = 0.

    python experiments/fig8_pendulum_slice.py                 # 256 x 256, MJX
    python experiments/fig8_pendulum_slice.py --simulator analytic --grid 600
    python experiments/fig8_pendulum_slice.py --quick
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from experiments import common  # noqa: E402

BALANCE_FRACTION = 0.25


def main(argv=None):
    parser = common.make_parser("fig8_pendulum_slice", __doc__, runs=1, evaluations=1)
    parser.add_argument("--grid", type=common.positive_int, default=None,
                        help="grid points per axis (default 256)")
    parser.add_argument("--omega-weight", type=float, default=25.0)
    parser.add_argument("--range", type=common.positive_float, default=20.0,
                        help="both axes span [-range, range] (default 20)")
    parser.add_argument("--simulator", choices=("analytic", "mjx"), default="mjx")
    parser.add_argument("--steps", type=common.positive_int, default=None,
                        help="episode length (default 2000)")
    parser.add_argument("--damping", type=float, default=None,
                        help="joint damping (default: the task's 0.01)")
    parser.add_argument("--chunk", type=common.positive_int, default=65536,
                        help="rollouts per batched call (memory bound; default 65536)")
    args = common.parse_args(parser, argv, defaults={"grid": 256, "steps": 2000},
                             quick={"grid": 24, "steps": 200})
    import jax
    import mujoco

    from jpgpe.tasks.pendulum import Pendulum

    from jpgpe.tasks.pendulum import DEFAULT_DAMPING

    task = Pendulum(simulator=args.simulator, num_steps=args.steps,
                    damping=DEFAULT_DAMPING if args.damping is None else args.damping)
    n = args.grid
    axis = np.linspace(-args.range, args.range, n)
    w_angle, w_bias = np.meshgrid(axis, axis)  # rows: bias, columns: angle weight
    w = np.stack([w_bias.ravel(), w_angle.ravel(), np.full(n * n, args.omega_weight)], 1)
    if common.progress_enabled(args):
        print(f"[fig8] {n}x{n} = {n * n} rollouts of {task.num_steps} steps ({task.simulator})",
              flush=True)
    t0 = time.perf_counter()
    chunks = [np.asarray(jax.block_until_ready(task.rollout(w[i:i + args.chunk])))
              for i in range(0, n * n, args.chunk)]
    wall = time.perf_counter() - t0
    ret = np.concatenate(chunks).reshape(n, n)

    threshold = BALANCE_FRACTION * task.num_steps
    bal = ret >= threshold
    ib = np.unravel_index(np.argmax(ret), ret.shape)
    spin_ret = np.where(bal, -np.inf, ret)
    isp = np.unravel_index(np.argmax(spin_ret), ret.shape)
    summary = {
        "grid": n, "omega_weight": args.omega_weight, "range": args.range,
        "num_steps": task.num_steps, "simulator": task.simulator, "damping": task.damping,
        "threshold": threshold, "wall_s": wall,
        "rollouts_per_s": n * n / wall, "steps_per_s": n * n * task.num_steps / wall,
        "max_return": float(ret.max()),
        "balancing_optimum": {"bias": float(w_bias[ib]), "angle": float(w_angle[ib]),
                              "return": float(ret[ib])},
        "spinning_optimum": {"bias": float(w_bias[isp]), "angle": float(w_angle[isp]),
                             "return": float(spin_ret[isp])},
        "num_balancing_cells": int(bal.sum()),
        "fraction_balancing_cells": float(bal.mean()),
        "quantiles": {q: float(np.percentile(ret, q)) for q in (1, 10, 50, 90, 99)},
        "mirror_asymmetry_max": float(np.abs(ret - ret[::-1]).max()),
    }
    meta = common.metadata(args, mujoco=mujoco.__version__)
    np.savez_compressed(Path(args.out) / "slice.npz", returns=ret.astype(np.float32),
                        angle_weight=axis.astype(np.float32), bias_weight=axis.astype(np.float32),
                        omega_weight=np.float32(args.omega_weight))
    common.write_json(Path(args.out) / "summary.json", {**summary, "meta": meta})

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.2), dpi=110)
    ext = [-args.range, args.range, -args.range, args.range]
    for ax, vmax, title in ((axes[0], max(ret.max(), 1), "full scale"),
                            (axes[1], max(np.percentile(ret, 99.5), 1), "clipped to the spinning range")):
        im = ax.imshow(ret, origin="lower", extent=ext, aspect="auto", cmap="viridis",
                       vmin=0, vmax=vmax, interpolation="nearest")
        fig.colorbar(im, ax=ax, label="return (steps within 0.14 rad of upright)")
        label = f"balancing (return >= {threshold:g}): {bal.sum()} cells"
        if bal.sum() > 50:  # a region: outline it so the colours stay visible
            ax.contour(axis, axis, bal.astype(float), levels=[0.5], colors="r",
                       linewidths=0.8)
            ax.plot([], [], "r-", lw=0.8, label=label)
        else:  # isolated cells: circle each
            by, bx = np.nonzero(bal)
            ax.scatter(axis[bx], axis[by], s=30, facecolors="none", edgecolors="r", lw=0.8,
                       label=label)
        ax.plot(w_angle[isp], w_bias[isp], "wx", ms=9, mew=2,
                label=f"best spinning cell ({spin_ret[isp]:g})")
        ax.set_xlabel("angle weight w1")
        ax.set_ylabel("bias weight w0")
        ax.set_title(f"{title}; w_omega = {args.omega_weight:g}, damping {task.damping:g}, "
                     f"{task.simulator}", fontsize=10)
        ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(Path(args.out) / "fig8.png")
    plt.close(fig)
    common.print_table([{k: v for k, v in summary.items() if not isinstance(v, dict)}],
                       title="Fig. 8 slice")
    return {"rows": [summary], "out": str(args.out)}


if __name__ == "__main__":
    main()
