"""The Fig. 7 map's figures: the map itself, and Figs. 7 and 8 for one variant."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.lib import plots
from experiments.studies import fig7_design
from experiments.studies.fig7_design import GROUPS

COLUMNS = ("PGPE", "SyS K=2", "SyS K=3", "SyS K=5", "SyS K=10")


def map_figure(path: Path, rows, ver, variants) -> None:
    """Variants x algorithms, coloured by the fraction of final centres that balance; each
    cell reads 'centre/best/spin' counts, and a SyS-MPGPE cell is marked C (the paper's
    contrast holds), + (direction only) or R (reversed). Where variants differ in their run
    count, each variant's label gives it."""
    plt = plots.pyplot()
    names = [v["name"] for v in variants]
    frac = np.full((len(names), len(GROUPS)), np.nan)
    text = {}
    for r in rows:
        i, j = names.index(r["variant"]), GROUPS.index(r["algorithm"])
        frac[i, j] = r["centre_balancing"] / r["runs"]
        text[i, j] = f"{r['centre_balancing']}/{r['best_balancing']}/{r['centre_spinning']}"
    for x in ver:
        i, j = names.index(x["variant"]), GROUPS.index(x["algorithm"])
        mark = "C" if x["contrast"] else "+" if x["direction"] else "R" if x["reversed"] else ""
        text[i, j] = text[i, j] + (f" {mark}" if mark else "")
    fig, ax = plt.subplots(figsize=(8.5, 0.32 * len(names) + 1.6), dpi=110)
    im = ax.imshow(frac, cmap="viridis", vmin=0, vmax=1, aspect="auto")
    for (i, j), s in text.items():
        ax.text(j, i, s, ha="center", va="center", fontsize=6.5,
                color="k" if frac[i, j] > 0.6 else "w")
    ax.set_xticks(range(len(GROUPS)), COLUMNS, fontsize=8)
    counts = {n: min(r["runs"] for r in rows if r["variant"] == n) for n in names}
    mixed = len(set(counts.values())) > 1  # then each variant says its run count
    ax.set_yticks(range(len(names)), [f"{n} ({counts[n]})" if mixed else n for n in names],
                  fontsize=7)
    runs = " or ".join(str(n) for n in sorted({r["runs"] for r in rows}))
    ax.set_title(f"Fig. 7 map: final centres balancing (of {runs} runs); cell = centre/best "
                 "sample/spinning; C contrast, + direction, R reversed", fontsize=8)
    fig.colorbar(im, ax=ax, fraction=0.04, label="fraction of final centres balancing")
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def fig7_figure(path: Path, d, variant) -> None:
    """Fig. 7 for one variant: search-centre return and mean sample return over evaluations
    (mean +- sd over runs, dashed min/max) for every algorithm."""
    x = d["curve_evaluations"]
    runs = {}
    for g, label in zip(GROUPS, COLUMNS):
        m = (d["group"] == g) & (d["variant_index"] == variant["index"])
        if m.any():
            runs[label] = {"evaluations": x, "center_reward": d["centre_curve"][m],
                           "mean_reward": d["mean_curve"][m]}
    plots.plot_curves(path, runs, keys=("center_reward", "mean_reward"),
                      title=variant["name"], ylabel="return (steps in zone)",
                      hline=variant["num_steps"] / 4, hline_label="balancing threshold T/4")


def slice_returns(variant, grid: int, omega_weight: float = 25.0, span: float = 20.0,
                  window=None):
    """Returns on the (bias, angle weight) grid at w_omega = ``omega_weight``: ``(grid,
    grid)`` (rows bias, columns angle weight), and the axes ``(angle axis, bias axis)``;
    both span [−span, span] unless ``window`` = (angle low, high, bias low, high)."""
    import jax
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import traced_constants as tc

    lo_a, hi_a, lo_b, hi_b = window if window is not None else (-span, span, -span, span)
    axes = np.linspace(lo_a, hi_a, grid), np.linspace(lo_b, hi_b, grid)
    w_angle, w_bias = np.meshgrid(*axes)
    w = np.stack([w_bias.ravel(), w_angle.ravel(), np.full(grid * grid, omega_weight)], 1)
    v = tc.stack([fig7_design.constants(variant)] * (grid * grid))
    run = jax.jit(lambda v, w: tc.returns(v, w, variant["num_steps"])[0])
    return np.asarray(run(v, jnp.asarray(w, jnp.float32))).reshape(grid, grid), axes


def fig8_figure(path: Path, variant, grid: int, omega_weight: float = 25.0,
                points=None, points_label: str = "", window=None) -> None:
    """Fig. 8 for one variant: the return over (angle weight, bias) at w_omega =
    ``omega_weight`` (over ``window``, see :func:`slice_returns`), full scale and clipped to
    the non-balancing range; ``points`` ``(N, 2)`` (angle weight, bias) are marked."""
    plt = plots.pyplot()
    ret, (x, y) = slice_returns(variant, grid, omega_weight, window=window)
    h = variant["num_steps"] / 4
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=110)
    ext = (x[0], x[-1], y[0], y[-1])
    for ax, vmax, title in ((axes[0], None, "return"),
                            (axes[1], h, "clipped at T/4 (spinning range)")):
        im = ax.imshow(ret, origin="lower", extent=ext, cmap="magma", vmax=vmax,
                       aspect="auto")
        if points is not None and len(points):
            ax.scatter(points[:, 0], points[:, 1], s=12, facecolors="none", edgecolors="c",
                       linewidths=0.8, label=points_label)
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel("angle weight w1")
        ax.set_ylabel("bias weight w0")
        ax.set_title(f"{variant['name']}, w_omega = {omega_weight:g}: {title}", fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046)
    bal = ret >= h
    axes[0].text(0.02, 0.02, f"{int(bal.sum())} of {ret.size} cells >= T/4, max "
                 f"{ret.max():.0f}", transform=axes[0].transAxes, color="w", fontsize=7)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)
