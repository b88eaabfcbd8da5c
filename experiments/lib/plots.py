"""The paper-style curve plot (mean over runs, a ± std band, dashed min/max), and
:func:`save`, the one way result figures are written (compact PNG)."""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .runs import curves_of

CURVE_TITLES = {"best_so_far": "best sample so far", "center_reward": "search centre",
                "mean_reward": "mean sample reward"}


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path | str, **savefig_kwargs) -> Path:
    """Write ``fig`` to ``path``: a PNG with an adaptive 256-colour palette (a third of the
    bytes of matplotlib's RGBA for these plots), any other format as matplotlib writes it."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        fig.savefig(path, **savefig_kwargs)
        return path
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **savefig_kwargs)
    compact_png(buf, path)
    return path


def compact_png(source, path: Path | str) -> None:
    """Re-encode the PNG ``source`` (a path or file object) at ``path`` with an adaptive
    256-colour palette (a paletted PNG is kept as it is)."""
    from PIL import Image

    with Image.open(source) as im:
        im.load()
        out = im if im.mode == "P" else im.convert("RGB").quantize(
            256, method=Image.Quantize.MEDIANCUT)
        out.save(path, format="PNG", optimize=True)


def _panel(ax, runs: Mapping[str, Any], key: str, colors, minmax: bool) -> None:
    for i, (label, res) in enumerate(runs.items()):
        c = curves_of(res)
        x = c["evaluations"].astype(float)
        y = np.atleast_2d(c[key]).astype(float)
        color = colors[i % len(colors)]
        mean, std = y.mean(0), y.std(0)
        ax.plot(x, mean, color=color, lw=1.6, label=f"{label} (n={y.shape[0]})")
        ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2, lw=0)
        if minmax and y.shape[0] > 1:
            ax.plot(x, y.min(0), color=color, lw=0.7, ls="--")
            ax.plot(x, y.max(0), color=color, lw=0.7, ls="--")


def plot_curves(path: Path | str, runs: Mapping[str, Any], *,
                keys: str | Sequence[str] = ("mean_reward", "center_reward", "best_so_far"),
                title: str = "", ylabel: str = "reward", hline: float | None = None,
                hline_label: str = "optimum", logy: bool = False, minmax: bool = True,
                legend_loc: str = "best") -> Path:
    """Per label the mean curve over runs, a ± std band and dashed min/max; one panel a key.

    Args:
      path: PNG file to write.
      runs: label -> OptimizeResult or curves dict (each with ``evaluations`` and the keys).
      keys: the curve(s) to plot, one panel each (best_so_far, center_reward, mean_reward).
      hline: draw a horizontal reference line (e.g. the known optimum).
      logy: symmetric-log y axis (minimisation plots).
    """
    plt = pyplot()
    keys = (keys,) if isinstance(keys, str) else tuple(keys)
    fig, axes = plt.subplots(1, len(keys), figsize=(5.6 * len(keys), 4.3), dpi=100,
                             squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, key in zip(axes[0], keys):
        _panel(ax, runs, key, colors, minmax)
        if hline is not None:
            ax.axhline(hline, color="k", lw=0.8, ls=":", label=hline_label)
        if logy:
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("evaluations")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
        ax.set_ylabel(ylabel)
        name = CURVE_TITLES.get(key, key)
        ax.set_title(f"{title} — {name}" if title else name, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc=legend_loc, fontsize=7)
    fig.tight_layout()
    save(fig, path)
    plt.close(fig)
    return Path(path)
