"""Fig. 8: the pendulum's return over a 2-D slice (angle weight x bias weight, fixed w_omega).

The pendulum is ``--model``'s (see ``experiments.figures.fig7_pendulum``): by default the
author's PyBrain pendulum, where the registered Fig. 7 map reproduced the paper's contrast.
The slice goes through the balancing optimum found there: w_omega = 35.46, the median
velocity weight of the map's 26 balancing SyS-MPGPE K = 10 final centres on that model
(``experiments.paper.FIG8_OMEGA_WEIGHTS``; at the registered w_omega = 25 no cell of that
model balances). ``--model ours`` draws our pole's registered slice at w_omega = 25.

One batched rollout of a dense grid (``--grid`` x ``--grid`` controllers). The image shows
the sharp, sparse balancing optima (return >= a quarter of the episode, circled) and the
broad spinning plateau with its smooth gradients (right panel: colour scale clipped to the
spinning range). By the bias mirror symmetry the picture is symmetric about bias = 0.

Writes to --out: ``slice.npz`` (the returns and the axes), ``summary.json`` (the model in
``model``), ``manifest.json`` and ``fig8.png``.

The analytic twin simulates it by default, as in the map (``--simulator mjx`` for MuJoCo
MJX: on a CPU about 20 min for the PyBrain model's 256 x 256 grid, whose Coulomb friction
needs MuJoCo's constraint solver; seconds for the twin).

    python -m experiments.figures.fig8_pendulum_slice                 # 256 x 256
    python -m experiments.figures.fig8_pendulum_slice --model ours    # our pole, w_omega 25
    python -m experiments.figures.fig8_pendulum_slice --simulator mjx --grid 600
    python -m experiments.figures.fig8_pendulum_slice --quick
"""
from __future__ import annotations

import time

import numpy as np

from experiments import paper
from experiments.lib import cli, pendulum_model, plots, records, tables

EXPERIMENT = "fig8_pendulum_slice"
FIGURE = paper.FIGURES["fig8"]


def build_parser():
    o = FIGURE.options
    p = cli.figure_parser(FIGURE, EXPERIMENT, __doc__, module=__spec__.name)
    p.add_argument("--grid", type=cli.positive_int, default=None,
                   help=f"grid points per axis (default {o['grid']})")
    weights = ", ".join(f"{k} {v:g}" for k, v in paper.FIG8_OMEGA_WEIGHTS.items())
    p.add_argument("--omega-weight", type=float, default=None,
                   help=f"the velocity weight of the slice (default: the model's, {weights})")
    p.add_argument("--range", type=cli.positive_float, default=FIGURE.interval[1],
                   help=f"both axes span [-range, range] (default {FIGURE.interval[1]:g})")
    pendulum_model.add_options(p)
    p.add_argument("--chunk", type=cli.positive_int, default=65536,
                   help="rollouts per batched call (memory bound; default 65536)")
    return p


def returns_on_grid(args, task):
    """The returns ``(grid, grid)`` (rows: bias, columns: angle weight), axis, wall-clock."""
    import jax

    n = args.grid
    axis = np.linspace(-args.range, args.range, n)
    w_angle, w_bias = np.meshgrid(axis, axis)
    w = np.stack([w_bias.ravel(), w_angle.ravel(), np.full(n * n, args.omega_weight)], 1)
    if cli.progress_enabled(args):
        print(f"[fig8] {n}x{n} = {n * n} rollouts of {task.num_steps} steps ({task.simulator})",
              flush=True)
    t0 = time.perf_counter()
    chunks = [np.asarray(jax.block_until_ready(task.rollout(w[i:i + args.chunk])))
              for i in range(0, n * n, args.chunk)]
    wall = time.perf_counter() - t0
    return np.concatenate(chunks).reshape(n, n), axis, wall


def summarize_slice(args, task, ret, axis, wall) -> dict:
    """The slice's statistics: optima (balancing and spinning), quantiles, symmetry."""
    n = args.grid
    w_angle, w_bias = np.meshgrid(axis, axis)
    threshold = paper.BALANCE_FRACTION * task.num_steps
    bal = ret >= threshold
    ib = np.unravel_index(np.argmax(ret), ret.shape)
    spin_ret = np.where(bal, -np.inf, ret)
    isp = np.unravel_index(np.argmax(spin_ret), ret.shape)
    return {
        "model": args.model, "grid": n, "omega_weight": args.omega_weight,
        "range": args.range,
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


def plot_slice(path, args, task, ret, axis, summary) -> None:
    """Two panels (full colour scale, clipped to the spinning range); balancing cells red."""
    plt = plots.pyplot()
    threshold = summary["threshold"]
    bal = ret >= threshold
    spin = summary["spinning_optimum"]
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.2), dpi=110)
    ext = [-args.range, args.range, -args.range, args.range]
    for ax, vmax, title in ((axes[0], max(ret.max(), 1), "full scale"),
                            (axes[1], max(np.percentile(ret, 99.5), 1),
                             "clipped to the spinning range")):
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
        ax.plot(spin["angle"], spin["bias"], "wx", ms=9, mew=2,
                label=f"best spinning cell ({spin['return']:g})")
        ax.set_xlabel("angle weight w1")
        ax.set_ylabel("bias weight w0")
        ax.set_title(f"{args.model} model ({paper.PENDULUM_MODELS[args.model]}), "
                     f"{task.simulator}\n{title}; w_omega = {args.omega_weight:g}",
                     fontsize=9)
        ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def main(argv=None):
    args = cli.parse_args(build_parser(), argv, defaults=dict(FIGURE.options),
                          quick=FIGURE.quick)
    import mujoco

    if args.omega_weight is None:
        args.omega_weight = paper.FIG8_OMEGA_WEIGHTS[args.model]
    task = pendulum_model.task(args)
    meta = records.metadata(args, mujoco=mujoco.__version__,
                            task=pendulum_model.record(args, task))
    ret, axis, wall = returns_on_grid(args, task)
    summary = summarize_slice(args, task, ret, axis, wall)
    np.savez_compressed(args.out / "slice.npz", returns=ret.astype(np.float32),
                        angle_weight=axis.astype(np.float32), bias_weight=axis.astype(np.float32),
                        omega_weight=np.float32(args.omega_weight))
    records.write_json(args.out / "summary.json", {**summary, "meta": meta})
    plot_slice(args.out / "fig8.png", args, task, ret, axis, summary)
    records.write_manifest(args.out, meta, figure=FIGURE.name, experiment=EXPERIMENT,
                           model=args.model)
    tables.print_table([{k: v for k, v in summary.items() if not isinstance(v, dict)}],
                       title="Fig. 8 slice")
    return {"experiment": EXPERIMENT, "rows": [summary], "out": str(args.out)}


if __name__ == "__main__":
    main()
