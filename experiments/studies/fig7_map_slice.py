"""Fig. 8's slice through the balancing solutions the map's runs found (exploratory).

The registered Fig. 8 slice fixes w_omega = 25; the balancing final centres of the PyBrain
variant lie at larger w_omega. This draws the (angle weight, bias) slice at the median
w_omega of one algorithm's balancing final centres and marks those centres (their own
w_omega differs from the slice's, so the marks are projections).

    python -m experiments.studies.fig7_map_slice --folder results/fig7_map/cpu_pybrain_r30
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from experiments.lib import cli
from experiments.studies import fig7_map_plots as plots
from experiments.studies.fig7_design import META_FILE, PYBRAIN_VARIANT, read_meta, read_runs


def balancing_centres(folder: Path, group: str, variant: dict) -> np.ndarray:
    """``(N, 3)`` final centres (bias, angle, omega weights) of ``group``'s balancing runs."""
    d = read_runs(folder)
    keep = ((d["group"] == group) & (d["variant_index"] == variant["index"])
            & (d["centre_return"] >= variant["num_steps"] / 4))
    return d["centre"][keep]


def around(x: np.ndarray, y: np.ndarray) -> list[float]:
    """A window twice the range of the points in each direction (at least 1 wide)."""
    out = []
    for v in (x, y):
        mid, half = 0.5 * (v.min() + v.max()), max(v.max() - v.min(), 1.0)
        out += [float(mid - half), float(mid + half)]
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(prog="python -m experiments.studies.fig7_map_slice",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--folder", type=Path, required=True, help="a fig7_map output folder")
    p.add_argument("--group", default="sys_mpgpe_k10", help="whose balancing centres")
    p.add_argument("--variant", default=PYBRAIN_VARIANT, help="variant name")
    p.add_argument("--grid", type=cli.positive_int, default=256, help="cells per axis")
    p.add_argument("--window", type=cli.float_list, default=None,
                   help="angle low,high,bias low,high of the slice (default: a box around "
                        "the centres, twice their range)")
    args = p.parse_args(argv)
    meta = read_meta(args.folder)
    variant = next((v for v in meta["variants"] if v["name"] == args.variant), None)
    if variant is None:
        p.error(f"variant {args.variant!r} is not in {args.folder}/{META_FILE}")
    centres = balancing_centres(args.folder, args.group, variant)
    if not len(centres):
        p.error(f"{args.group} has no balancing final centre in {args.folder}")
    omega = float(np.median(centres[:, 2]))
    window = args.window or around(centres[:, 1], centres[:, 0])
    if len(window) != 4:
        p.error(f"--window takes 4 numbers (angle low,high,bias low,high), got {window}")
    out = args.folder / f"fig8_slice_{args.group}.png"
    plots.fig8_figure(out, variant, args.grid, omega_weight=round(omega, 2),
                      points=centres[:, [1, 0]], window=window,
                      points_label=f"{len(centres)} balancing centres of {args.group}")
    print(f"wrote {out} (w_omega = {omega:.2f}, {len(centres)} centres)")
    return {"omega_weight": omega, "centres": len(centres), "figure": str(out)}


if __name__ == "__main__":
    main()
