"""Shrink committed result folders to what their figures, tests and reports read, and keep
each folder's ``manifest.json`` file list true.

    python -m tools.compact_results best results/fig2_rastrigin_max/*.npz
    python -m tools.compact_results map results/fig7_map/cpu_map_r30
    python -m tools.compact_results manifests results/fig2_rastrigin_max ...

``best``: a run set's ``<name>.npz`` keeps its per-run ``best_so_far`` curves (and
``evaluations``, ``best_reward``, ``num_nonfinite``); the centre and mean-sample curves
stay aggregated in ``<name>.csv``. ``map``: ``runs.npz`` of a merged Fig. 7 map folder,
made from the ``runs.npz`` of the folders its ``--merge`` command names, in that order
(:func:`experiments.studies.fig7_map_report.merged_runs`), without the SyS-MPGPE mixtures
and with the curves at every ``--every``-th log point (the last one included): what the
map's report reads. ``manifests``: refresh the file lists of the manifests of the given
folders (or the nearest one above) and add a ``reduced`` record (date, commit).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from experiments.lib import records
from tools.compact_pngs import refresh_manifests

BEST_KEYS = ("evaluations", "best_so_far", "best_reward", "num_nonfinite")
CURVES = ("centre_curve", "mean_curve")


def best_only(path: Path) -> None:
    """Rewrite the run set ``path`` with only :data:`BEST_KEYS`."""
    with np.load(path) as z:
        kept = {k: z[k] for k in BEST_KEYS if k in z.files}
    np.savez_compressed(path, **kept)


def merge_command_folders(folder: Path) -> list[str]:
    """The folders named by the ``--merge`` command in ``folder``'s manifest."""
    command = json.loads((folder / records.MANIFEST).read_text())["command"].split()
    return command[command.index("--merge") + 1].split(",")


def map_runs(folder: Path, every: int = 20) -> dict:
    """The map report's arrays of the folders merged into ``folder``."""
    from experiments.studies.fig7_map_report import merged_runs

    d, _ = merged_runs(merge_command_folders(folder))
    points = np.arange(every - 1, d["curve_evaluations"].size, every)
    out = {k: v for k, v in d.items() if not k.startswith("sys_mpgpe_k")}
    out.update({k: d[k][:, points] for k in CURVES},
               curve_evaluations=d["curve_evaluations"][points])
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("best", "map", "manifests"))
    p.add_argument("paths", nargs="+", type=Path)
    p.add_argument("--every", type=int, default=20, help="map: keep every N-th log point")
    p.add_argument("--what", default="files reduced by tools.compact_results",
                   help="manifests: what was done, for the reduced record")
    args = p.parse_args(argv)
    if args.what == "best":
        for path in args.paths:
            best_only(path)
    elif args.what == "map":
        for folder in args.paths:
            np.savez_compressed(folder / "runs.npz", **map_runs(folder, args.every))
    else:
        refresh_manifests([f / records.MANIFEST for f in args.paths],
                          what=args.what, key="reduced")


if __name__ == "__main__":
    main()
