"""The Fig. 7 map's report: per-cell counts, the pre-registered verdicts, and the figures.

Reads ``runs.npz`` and ``meta.json`` of a :mod:`experiments.studies.fig7_map` folder and
writes ``cells.csv``, ``summary.json``, ``map.png``, ``fig7.png`` and (``fig8_grid`` > 0)
``fig8.png``. Outcomes and verdicts are those of docs/research/fig7_map.md (pre-registration
§4 and §6): a final centre *balances* when its return is at least T/4, *spins* when it does
not and ends at least 2 full turns from the start.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from experiments.lib import records
from experiments.studies import fig7_design, fig7_map_plots as plots
from experiments.studies.fig7_design import (GROUPS, META_FILE, PYBRAIN_VARIANT, read_meta,
                                             read_runs)


def fisher_greater(a: int, n1: int, b: int, n2: int) -> float:
    """One-sided Fisher exact p that a/n1 exceeds b/n2: P(X >= a), X hypergeometric."""
    k, n = a + b, n1 + n2
    total = math.comb(n, k)
    return sum(math.comb(n1, x) * math.comb(n2, k - x)
               for x in range(a, min(n1, k) + 1)) / total


def labels(centre_return, final_qpos, num_steps):
    """Per run: 'balancing', 'spinning' or 'other' (pre-registration §4)."""
    bal = centre_return >= num_steps / 4
    spin = ~bal & (np.abs(final_qpos) >= 4 * np.pi)
    return np.where(bal, "balancing", np.where(spin, "spinning", "other"))


def cell_rows(d, variants) -> list[dict]:
    """One row per (variant, algorithm) present: counts and means."""
    rows = []
    for v in variants:
        for g in GROUPS:
            m = (d["group"] == g) & (d["variant_index"] == v["index"])
            if not m.any():
                continue
            lab = labels(d["centre_return"][m], d["centre_final_qpos"][m], v["num_steps"])
            rows.append({
                "variant": v["name"], "variant_index": v["index"], "algorithm": g,
                "runs": int(m.sum()), "centre_balancing": int((lab == "balancing").sum()),
                "best_balancing": int((d["best_return"][m] >= v["num_steps"] / 4).sum()),
                "centre_spinning": int((lab == "spinning").sum()),
                "centre_other": int((lab == "other").sum()),
                # not pre-registered: the final centre's episode ends inside the zone
                "centre_ends_upright": int((np.abs(np.pi - np.mod(d["centre_final_qpos"][m],
                                                                  2 * np.pi)) < 0.14).sum()),
                "centre_return_mean": round(float(d["centre_return"][m].mean()), 1),
                "best_return_mean": round(float(d["best_return"][m].mean()), 1),
                "final_mean_sample_return": round(float(d["mean_curve"][m, -1].mean()), 1),
            })
    return rows


def verdict(sys_row: dict, pgpe_row: dict) -> dict:
    """The pre-registered comparison of one SyS-MPGPE cell with PGPE on its variant."""
    a, n1 = sys_row["centre_balancing"], sys_row["runs"]
    b, n2 = pgpe_row["centre_balancing"], pgpe_row["runs"]
    p_up, p_down = fisher_greater(a, n1, b, n2), fisher_greater(b, n2, a, n1)
    contrast = (a >= 2 * n1 / 3 and b <= n2 / 3 and pgpe_row["centre_spinning"] >= n2 / 2
                and p_up < 0.01)
    return {"variant": sys_row["variant"], "algorithm": sys_row["algorithm"],
            "p_sys_greater": p_up, "p_pgpe_greater": p_down, "contrast": bool(contrast),
            "direction": bool(a > b and p_up < 0.05), "reversed": bool(b > a and p_down < 0.05)}


def verdicts(rows) -> list[dict]:
    """Every SyS-MPGPE cell's :func:`verdict` against the PGPE cell of its variant."""
    pgpe = {r["variant"]: r for r in rows if r["algorithm"] == "pgpe"}
    return [verdict(r, pgpe[r["variant"]]) for r in rows
            if r["algorithm"] != "pgpe" and r["variant"] in pgpe]


def totals(ver, variants) -> dict:
    """The primary and secondary counts of pre-registration §6."""
    names = [v["name"] for v in variants]

    def count(key, only=None):
        return sum(any(x[key] for x in ver if x["variant"] == n
                       and (only is None or x["algorithm"] == only)) for n in names)

    return {"variants_run": len(names),
            "contrast_any_k": count("contrast"), "contrast_k10": count("contrast", "sys_mpgpe_k10"),
            "direction_any_k": count("direction"), "reversed_any_k": count("reversed"),
            "contrast_variants": [n for n in names if any(
                x["contrast"] for x in ver if x["variant"] == n)]}


def merged_runs(folders) -> tuple[dict, dict]:
    """The ``runs.npz`` arrays of ``folders`` concatenated, and a meta with every folder's
    variants (in design order) and ``merged_from``. The folders must share the groups and
    curve points, describe a variant alike, and hold no (group, variant, run) twice."""
    parts = [read_runs(f) for f in folders]
    metas = [read_meta(f) for f in folders]
    variants = {}
    for f, d, m in zip(folders, parts, metas):
        if set(d) != set(parts[0]) or not np.array_equal(d["curve_evaluations"],
                                                         parts[0]["curve_evaluations"]):
            raise ValueError(f"{f} does not hold the groups and curve points of {folders[0]}: "
                             "only runs of one design can be merged")
        for v in m["variants"]:
            if variants.setdefault(v["index"], v) != v:
                raise ValueError(f"{f} describes variant {v['index']} unlike an earlier folder")
    d = {k: (parts[0][k] if k == "curve_evaluations" else
             np.concatenate([p[k] for p in parts])) for k in parts[0]}
    ids = list(zip(d["group"], d["variant_index"], d["run_index"]))
    if len(set(ids)) != len(ids):
        raise ValueError(f"{', '.join(map(str, folders))} hold some (algorithm, variant, run) "
                         "more than once: merge folders of disjoint runs")
    meta = dict(metas[0], variants=[variants[i] for i in sorted(variants)],
                merged_from=[str(f) for f in folders],
                timing=[m.get("timing") for m in metas], command=[m.get("command") for m in metas],
                git_commit=[m.get("git_commit") for m in metas])
    return d, meta


def merge(folders, out: Path, fig8_grid: int = 0) -> dict:
    """The report (:func:`report_arrays`: cells, summary, map) of several folders' runs
    together, in ``out``; the runs stay in their folders."""
    d, meta = merged_runs(folders)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records.write_json(out / META_FILE, meta)
    return report_arrays(out, d, meta, fig8_grid, fig7=False)


def at_registered_runs(rows, ver, runs: int = 30) -> dict:
    """The primary count over the variants whose five cells all have the registered
    ``runs`` (pre-registration §7: "X of the N variants with 30 runs")."""
    names = [n for n in dict.fromkeys(r["variant"] for r in rows)
             if sum(r["runs"] >= runs for r in rows if r["variant"] == n) == len(GROUPS)]
    contrast = [n for n in names if any(x["contrast"] for x in ver if x["variant"] == n)]
    return {"runs": runs, "variants": len(names), "names": names,
            "contrast_any_k": len(contrast), "contrast_variants": contrast}


def report(folder: Path, fig8_grid: int = 256) -> dict:
    """Write the report files of ``folder``; returns the summary."""
    folder = Path(folder)
    return report_arrays(folder, read_runs(folder), read_meta(folder), fig8_grid)


def report_arrays(folder: Path, d: dict, meta: dict, fig8_grid: int, fig7: bool = True) -> dict:
    """Write ``cells.csv``, ``summary.json`` and the figures of the runs ``d`` to ``folder``
    (Fig. 7's curves and Fig. 8's slice of the PyBrain variant only with ``fig7``)."""
    variants = meta["variants"]
    rows = cell_rows(d, variants)
    ver = verdicts(rows)
    records.write_csv(folder / "cells.csv", rows)
    summary = {"totals": totals(ver, variants), "at_registered_runs": at_registered_runs(rows, ver),
               "cells": rows, "verdicts": ver,
               "timing": meta.get("timing"), "command": meta.get("command"),
               "machine": meta.get("machine"), "git_commit": meta.get("git_commit")}
    records.write_json(folder / "summary.json", summary)
    plots.map_figure(folder / "map.png", rows, ver, variants)
    pyb = [v for v in variants if v["name"] == PYBRAIN_VARIANT]
    if pyb and fig7:
        plots.fig7_figure(folder / "fig7.png", d, pyb[0])
        if fig8_grid:
            plots.fig8_figure(folder / "fig8.png", pyb[0], fig8_grid)
    print_cells(rows, ver, {**summary["totals"], "at_registered_runs": {
        k: v for k, v in summary["at_registered_runs"].items() if k != "names"}})
    return summary


def print_cells(rows, ver, tot) -> None:
    """Every cell on stdout, with its verdict."""
    by = {(x["variant"], x["algorithm"]): x for x in ver}
    for r in rows:
        x = by.get((r["variant"], r["algorithm"]))
        mark = "" if x is None else (" CONTRAST" if x["contrast"] else " direction" if
                                     x["direction"] else " reversed" if x["reversed"] else "")
        print(f"{r['variant']:38s} {r['algorithm']:14s} centre {r['centre_balancing']:2d}/"
              f"{r['runs']} best {r['best_balancing']:2d} spin {r['centre_spinning']:2d}"
              f" centre mean {r['centre_return_mean']:7.1f}{mark}")
    print(json.dumps(tot))


def combine(folders, out: Path) -> dict:
    """One map of several folders' cells (a variant's cells from the first folder that has
    them): ``out/cells.csv``, ``out/map.png`` and ``out/summary.json``."""
    rows, ver, seen = [], [], set()
    for folder in folders:
        s = json.loads((Path(folder) / "summary.json").read_text())
        new = {r["variant"] for r in s["cells"]} - seen
        rows += [dict(r, folder=Path(folder).name) for r in s["cells"] if r["variant"] in new]
        ver += [x for x in s["verdicts"] if x["variant"] in new]
        seen |= new
    variants = [v for v in fig7_design.design() if v["name"] in seen]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records.write_csv(out / "cells.csv", rows)
    plots.map_figure(out / "map.png", rows, ver, variants)
    summary = {"folders": [str(f) for f in folders], "totals": totals(ver, variants),
               "verdicts": ver}
    records.write_json(out / "summary.json", summary)
    return summary
