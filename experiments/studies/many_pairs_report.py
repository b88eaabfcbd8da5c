"""The many-pairs study's report: per-cell counts, the registered verdicts, one figure.

Reads ``runs.npz`` and ``meta.json`` of a :mod:`experiments.studies.many_pairs` folder and
writes ``cells.csv``, ``summary.json`` and ``pairs.png``. Outcomes are the Fig. 7 map's
(:func:`experiments.studies.fig7_map_report.labels`: a final centre balances when its
return is at least T/4). Verdicts (docs/lab-notes/MANY_PAIRS_PREREGISTRATION.md §5): a cell
at P pairs is *worse* when the one-sided Fisher exact p that one pair balances more often is
below 0.05, *better* when the p of the other direction is; a rule is *never worse* on an
algorithm when none of its P > 1 cells is worse.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.lib import records
from experiments.studies.fig7_map_report import fisher_greater, labels

ALPHA = 0.05
#: the secondary criterion's tolerance: P pairs may balance this fraction of runs less often
TOLERANCE = 0.1
LABELS = {"pgpe": "PGPE", "sys_mpgpe_k5": "SyS-MPGPE K=5", "sys_mpgpe_k10": "SyS-MPGPE K=10"}


def cell_rows(d, variants) -> list[dict]:
    """One row per (variant, algorithm, rule, pairs) present: counts and means."""
    rows = []
    keys = sorted({(int(v), str(a), str(r), int(p)) for v, a, r, p in
                   zip(d["variant_index"], d["algorithm"], d["rule"], d["pairs"])},
                  key=lambda t: (t[0], list(LABELS).index(t[1]) if t[1] in LABELS else 9,
                                 t[3], t[2]))
    by_index = {v["index"]: v for v in variants}
    for vi, algo, rule, pairs in keys:
        v = by_index[vi]
        m = ((d["variant_index"] == vi) & (d["algorithm"] == algo) & (d["rule"] == rule)
             & (d["pairs"] == pairs))
        lab = labels(d["centre_return"][m], d["centre_final_qpos"][m], v["num_steps"])
        rows.append({
            "variant": v["name"], "variant_index": vi, "algorithm": algo, "rule": rule,
            "pairs": pairs, "runs": int(m.sum()),
            "centre_balancing": int((lab == "balancing").sum()),
            "best_balancing": int((d["best_return"][m] >= v["num_steps"] / 4).sum()),
            "centre_spinning": int((lab == "spinning").sum()),
            "centre_other": int((lab == "other").sum()),
            "centre_return_mean": round(float(d["centre_return"][m].mean()), 1),
            "final_mean_sample_return": round(float(d["mean_curve"][m, -1].mean()), 1),
            "centre_threshold": v["num_steps"] / 4,
        })
    return rows


def verdicts(rows) -> list[dict]:
    """Every P > 1 cell against the one-pair cell of its (variant, algorithm)."""
    one = {(r["variant"], r["algorithm"]): r for r in rows if r["pairs"] == 1}
    out = []
    for r in rows:
        base = one.get((r["variant"], r["algorithm"]))
        if r["pairs"] == 1 or base is None:
            continue
        a, n1, b, n2 = base["centre_balancing"], base["runs"], r["centre_balancing"], r["runs"]
        p_worse, p_better = fisher_greater(a, n1, b, n2), fisher_greater(b, n2, a, n1)
        out.append({"variant": r["variant"], "algorithm": r["algorithm"], "rule": r["rule"],
                    "pairs": r["pairs"], "one_pair": f"{a}/{n1}", "many_pairs": f"{b}/{n2}",
                    "p_worse": p_worse, "p_better": p_better,
                    "worse": bool(p_worse < ALPHA), "better": bool(p_better < ALPHA),
                    "within_tolerance": bool(b / n2 >= a / n1 - TOLERANCE - 1e-12)})
    return out


def rule_verdicts(ver) -> dict:
    """Per rule and algorithm: never worse (primary), and the strict secondary (no P > 1
    cell's balancing fraction more than TOLERANCE below one pair's); per rule the SyS-MPGPE
    balancing total over P > 1 (the registered tie-break)."""
    out = {}
    for rule in sorted({x["rule"] for x in ver}):
        mine = [x for x in ver if x["rule"] == rule]
        per_algo = {a: {"never_worse": not any(x["worse"] for x in mine if x["algorithm"] == a),
                        "within_tolerance": all(x["within_tolerance"] for x in mine
                                              if x["algorithm"] == a)}
                    for a in sorted({x["algorithm"] for x in mine})}
        total = sum(int(x["many_pairs"].split("/")[0]) for x in mine
                    if x["algorithm"] != "pgpe")
        out[rule] = {"algorithms": per_algo, "never_worse": all(
            v["never_worse"] for v in per_algo.values()), "sys_mpgpe_balancing_total": total}
    return out


def curves(d, rows, timing) -> list[dict]:
    """Per cell: evaluations, loop seconds and final centres balancing at every log point
    (folders written before the per-run curve axes: evaluations from ``timing``, no
    seconds)."""
    out = []
    for r in rows:
        m = ((d["variant_index"] == r["variant_index"]) & (d["algorithm"] == r["algorithm"])
             & (d["rule"] == r["rule"]) & (d["pairs"] == r["pairs"]))
        bal = d["centre_curve"][m] >= r["centre_threshold"]
        if "evaluations_curve" in d:
            evals, secs = d["evaluations_curve"][m][0].tolist(), d["elapsed_curve"][m][0].tolist()
        else:
            total, points = timing[str(r["pairs"])]["evaluations"], bal.shape[1]
            evals, secs = [total * (i + 1) // points for i in range(points)], None
        out.append({k: r[k] for k in ("variant", "algorithm", "rule", "pairs", "runs")} | {
            "evaluations": evals, "elapsed_s": secs, "centre_balancing": bal.sum(0).tolist()})
    return out


def balancing_within(curve_rows, seconds: float) -> list[dict]:
    """Per cell: the balancing count at the last log point whose loop time is within
    ``seconds`` (None where even the first log point took longer)."""
    out = []
    for c in curve_rows:
        if c["elapsed_s"] is None:
            continue
        i = int(np.searchsorted(c["elapsed_s"], seconds, side="right")) - 1
        out.append({k: c[k] for k in ("variant", "algorithm", "rule", "pairs", "runs")} | {
            "seconds": seconds, "elapsed_s": c["elapsed_s"][i] if i >= 0 else None,
            "evaluations": c["evaluations"][i] if i >= 0 else None,
            "centre_balancing": c["centre_balancing"][i] if i >= 0 else None})
    return out


def report(folder, at_seconds: float | None = None) -> dict:
    """Write the report files of ``folder`` (``wall_clock.csv`` too with ``at_seconds``);
    returns the summary."""
    folder = Path(folder)
    d = dict(np.load(folder / "runs.npz"))
    meta = json.loads((folder / "meta.json").read_text())
    rows = cell_rows(d, meta["variants"])
    ver = verdicts(rows)
    curve_rows = curves(d, rows, meta.get("timing") or {})
    for r in rows:
        del r["centre_threshold"]
    records.write_csv(folder / "cells.csv", rows)
    if at_seconds is not None:
        records.write_csv(folder / "wall_clock.csv", balancing_within(curve_rows, at_seconds))
    summary = {"rules": rule_verdicts(ver), "cells": rows, "verdicts": ver, "curves": curve_rows,
               "timing": meta.get("timing"), "command": meta.get("command"),
               "machine": meta.get("machine"), "git_commit": meta.get("git_commit")}
    records.write_json(folder / "summary.json", summary)
    figure(folder / "pairs.png", rows)
    print_cells(rows, ver, summary["rules"])
    return summary


def print_cells(rows, ver, rules) -> None:
    """Every cell on stdout with its verdict, then the per-rule verdicts."""
    by = {(x["variant"], x["algorithm"], x["rule"], x["pairs"]): x for x in ver}
    for r in rows:
        x = by.get((r["variant"], r["algorithm"], r["rule"], r["pairs"]))
        mark = "" if x is None else " WORSE" if x["worse"] else " better" if x["better"] else ""
        print(f"{r['variant']:34s} {r['algorithm']:14s} {r['rule']:10s} P={r['pairs']:<5d} "
              f"centre {r['centre_balancing']:2d}/{r['runs']} best {r['best_balancing']:2d} "
              f"spin {r['centre_spinning']:2d} mean {r['centre_return_mean']:6.1f}{mark}")
    print(json.dumps(rules))


def figure(path: Path, rows) -> None:
    """Fraction of final centres balancing against pairs, one panel per (variant,
    algorithm), one line per rule (the one-pair point is shared by every rule)."""
    from experiments.lib import plots

    plt = plots.pyplot()
    panels = sorted({(r["variant"], r["algorithm"]) for r in rows},
                    key=lambda t: (t[0], list(LABELS).index(t[1]) if t[1] in LABELS else 9))
    rules = sorted({r["rule"] for r in rows if r["pairs"] > 1}) or ["mean"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.4), dpi=110,
                             squeeze=False)
    for ax, (variant, algo) in zip(axes[0], panels):
        mine = [r for r in rows if r["variant"] == variant and r["algorithm"] == algo]
        one = [r for r in mine if r["pairs"] == 1]
        for j, rule in enumerate(rules):  # markers and dashes keep equal lines visible
            pts = sorted(one + [r for r in mine if r["rule"] == rule and r["pairs"] > 1],
                         key=lambda r: r["pairs"])
            ax.plot([r["pairs"] for r in pts], [r["centre_balancing"] / r["runs"] for r in pts],
                    marker="osD^v"[j % 5], markersize=9 - 1.5 * j, linestyle=("-", "--", ":",
                                                                               "-.")[j % 4],
                    label=rule)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("pairs per update (equal evaluations)")
        ax.set_title(f"{LABELS.get(algo, algo)}\n{variant}", fontsize=8)
    axes[0][0].set_ylabel("fraction of final centres balancing")
    axes[0][-1].legend(fontsize=7, title="pair_rule", title_fontsize=7)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)
