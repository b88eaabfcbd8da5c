"""The motor sweep's report: the map's outcomes and verdicts at every torque, and the reach.

Outcomes and verdicts are the Fig. 7 map's, by its own code
(:func:`experiments.studies.fig7_map_report.cell_rows` and ``verdicts``: a final centre
balances at return >= T/4; the paper's contrast, the direction and the reversal of each
SyS-MPGPE cell against PGPE at the same torque). The reach across the band is the
registration's (docs/research/motor_sweep.md §5). Writes ``summary.json``, ``torques.csv``
and ``balancing_vs_torque.png``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.lib import plots, records
from experiments.studies import fig7_map_report as map_report
from experiments.studies.fig7_design import GROUPS, PYBRAIN_VARIANT
from experiments.studies.fig7_map_plots import COLUMNS

#: the torque index of the map's own motor (0.253 N m), the middle of the five
MAP_TORQUE = 2
#: the map's 30-run counts on its PyBrain variant, shown beside the map's torque
MAP_SUMMARY = records.RESULTS_ROOT / "fig7_map" / "cpu_map_r30" / "summary.json"
SYS_GROUPS = GROUPS[1:]  # the SyS-MPGPE cells, K = 2, 3, 5, 10


def mark(x: dict) -> str:
    """The map's verdict label: C (the paper's contrast), d (direction only), R (reversed)."""
    return "C" if x["contrast"] else "d" if x["direction"] else "R" if x["reversed"] else ""


def arrays_of(cells: dict, variants) -> dict:
    """The finished cells' runs as one set of the map's per-run arrays (``cell_rows``'s)."""
    index = {v["torque_index"]: v["index"] for v in variants}
    keys = sorted(cells, key=lambda c: (c[0], GROUPS.index(c[1])))
    parts = [cells[k][0] for k in keys]
    if not parts:
        return {"group": np.array([], str), "variant_index": np.array([], int)}
    return {
        "group": np.concatenate([[s] * len(p["run_index"]) for (_, s), p in zip(keys, parts)]),
        "variant_index": np.concatenate([[index[t]] * len(p["run_index"])
                                         for (t, _), p in zip(keys, parts)]),
        **{k: np.concatenate([p[k] for p in parts]) for k in
           ("run_index", "centre_return", "centre_final_qpos", "best_return")},
        "mean_curve": np.concatenate([p["final_mean_sample_return"] for p in parts])[:, None],
    }


def torque_table(rows, ver, variants) -> list[dict]:
    """One row per torque: the counts centre/best/spinning of every algorithm present, each
    SyS-MPGPE cell's verdict label and p, and whether the contrast holds for some K."""
    from jpgpe.tasks.pendulum import physics

    table = []
    for v in variants:
        pole = physics.POLES[v["pole"]]
        row = {"torque_index": v["torque_index"], "u_max": v["u_max"],
               "torque_ratio": round(v["u_max"] / pole.gravity_torque, 4),
               "reversals": physics.pumping_reversals(
                   v["u_max"], inertia=pole.inertia, gravity_torque=pole.gravity_torque,
                   damping=v["damping"], coulomb=v["coulomb"])}
        for r in rows:
            if r["variant"] == v["name"]:
                g = r["algorithm"]
                row.update({"runs": r["runs"], f"{g}_centre": r["centre_balancing"],
                            f"{g}_best": r["best_balancing"], f"{g}_spin": r["centre_spinning"]})
        mine = [x for x in ver if x["variant"] == v["name"]]
        for x in mine:
            row[f"{x['algorithm']}_verdict"] = mark(x) or "-"
            row[f"{x['algorithm']}_p"] = float(f"{x['p_sys_greater']:.3g}")
        for key in ("contrast", "direction", "reversed"):
            row[f"{key}_any_k"] = any(x[key] for x in mine)
        table.append(row)
    return table


def reach(ver, variants) -> dict:
    """The registered reach (§5): where the contrast holds, and its reading."""
    def where(key, group=None):
        return [v["torque_index"] for v in variants if any(
            x[key] for x in ver if x["variant"] == v["name"]
            and (group is None or x["algorithm"] == group))]

    holds, n = where("contrast"), len(variants)
    if len(holds) == n:
        reading = "the result reaches across the band"
    elif MAP_TORQUE not in holds:
        reading = "not replicated at the map's torque"
    elif holds == [MAP_TORQUE]:
        reading = "only at the map's torque"
    else:
        reading = "part of the band"
    return {"reading": reading, "contrast_at": holds, "direction_at": where("direction"),
            "reversed_at": where("reversed"),
            "contrast_at_k5": where("contrast", "sys_mpgpe_k5"),
            "contrast_at_k10": where("contrast", "sys_mpgpe_k10"),
            "k_with_contrast_at_every_torque": [g for g in SYS_GROUPS
                                                if len(where("contrast", g)) == n]}


def map_counts() -> list[dict] | None:
    """The map's 30-run cells of its PyBrain variant (for comparison only), if committed."""
    if not MAP_SUMMARY.exists():
        return None
    cells = json.loads(MAP_SUMMARY.read_text())["cells"]
    return [c for c in cells if c["variant"] == PYBRAIN_VARIANT]


def report(out: Path, variants, band, cells: dict, registered_runs: int = 30) -> dict:
    """Write the report of the finished ``cells`` ((torque index, slug) -> (arrays, meta))."""
    out = Path(out)
    rows = map_report.cell_rows(arrays_of(cells, variants), variants)
    ver = map_report.verdicts(rows)
    table = torque_table(rows, ver, variants)
    complete = len(cells) == len(variants) * len(GROUPS)
    summary = {
        "band_nm": list(band), "torques_nm": [v["u_max"] for v in variants],
        "cells_done": len(cells), "cells_total": len(variants) * len(GROUPS),
        "at_registered_runs": complete and all(r["runs"] == registered_runs for r in rows),
        "reach": reach(ver, variants) if complete else None,
        "torques": table, "cells": rows, "verdicts": ver, "map_pybrain_variant": map_counts(),
        "loops": loops(cells),
    }
    records.write_json(out / "summary.json", summary)
    records.write_csv(out / "torques.csv", table)
    figure(out / "balancing_vs_torque.png", table, band, summary["map_pybrain_variant"])
    print(json.dumps({k: summary[k] for k in ("cells_done", "cells_total",
                                              "at_registered_runs", "reach")}))
    return summary


def loops(cells: dict) -> list[dict]:
    """The compiled loops that made the cells: command, code, machine, date, timing, cells."""
    out = {}
    for (t, slug), (_, m) in sorted(cells.items()):
        rec = {k: m.get(k) for k in ("command", "git_commit", "jpgpe_source_sha1", "date_utc")}
        rec.update(machine=m.get("machine", {}).get("device"), cpu=m.get("machine", {}).get("cpu"),
                   timing={k: v for k, v in (m.get("timing") or {}).items() if k != "chunk_end_s"})
        key = json.dumps(rec, sort_keys=True, default=str)
        out.setdefault(key, dict(rec, cells=[]))["cells"].append([t, slug])
    return list(out.values())


def figure(path: Path, table, band, map_cells) -> None:
    """Final centres balancing against torque, one line per algorithm, each SyS-MPGPE point
    labelled with its verdict; the band's ends dashed, the map's counts as open circles."""
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    runs = max((r.get("runs", 0) for r in table), default=0)
    for i, (g, label) in enumerate(zip(GROUPS, COLUMNS)):
        pts = [(r["u_max"], r[f"{g}_centre"], r.get(f"{g}_verdict", "")) for r in table
               if f"{g}_centre" in r]
        if not pts:
            continue
        x, y, m = zip(*pts)
        line, = ax.plot(x, y, "o-", lw=1.4, ms=4, label=label)
        for xi, yi, mi in zip(x, y, m):
            if mi not in ("", "-"):
                ax.annotate(mi, (xi, yi), textcoords="offset points", xytext=(4, 3 + 6 * i),
                            fontsize=7, color=line.get_color())
        ref = [c for c in map_cells or () if c["algorithm"] == g and c["runs"] == runs]
        if ref:
            u = next(r["u_max"] for r in table if r["torque_index"] == MAP_TORQUE)
            ax.plot([u], [ref[0]["centre_balancing"]], "o", mfc="none", ms=8,
                    color=line.get_color())
    for end in band:
        ax.axvline(end, color="0.5", ls="--", lw=0.8)
    for level in (2 * runs / 3, runs / 3):  # the contrast's SyS-MPGPE and PGPE counts
        ax.axhline(level, color="0.7", ls=":", lw=0.8)
    ax.set_xlabel("motor torque u_max (N m); dashed: the 3-reversal band's ends")
    ax.set_ylabel(f"final centres balancing (of {runs})")
    ax.set_title("PyBrain pendulum across its torque band (C contrast, d direction, "
                 "R reversed; open: the map's 30 runs)", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)
