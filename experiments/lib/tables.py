"""Plain-text tables of run sets; the table format itself is :mod:`tools.reporting`'s.

    from experiments.lib import tables
    print(tables.format_table(rows, ["algorithm", "runs", "final_best"]))
    tables.print_table(rows, title="Fig. 2")
    tables.summary_row("SyS-MPGPE", summary)   # one row of a run set's summary
"""
from __future__ import annotations

from typing import Any, Mapping

from tools.reporting import fmt, format_table, print_table  # noqa: F401 - re-exported


def summary_row(label: str, summary: Mapping[str, Any], *, scale: float | None = None) -> dict:
    """One table row from a run set's summary (:func:`experiments.lib.runs.summarize`).

    Columns: algorithm, runs, final_best (mean), final_best_std, final_center and, when the
    summary has a threshold, reached ("k/R"), reach_mean, reach_min, reach_max. ``scale``
    divides the rewards (e.g. by the optimum, to give fractions of it).
    """
    def val(stat_key: str, field: str = "mean") -> float | None:
        v = (summary.get(stat_key) or {}).get(field)
        return None if v is None else (v / scale if scale else v)

    row = {"algorithm": label, "runs": summary.get("runs"),
           "final_best": val("final_best_so_far"),
           "final_best_std": val("final_best_so_far", "std"),
           "final_center": val("final_center_reward")}
    reach = summary.get("reach_best_so_far")
    if reach:
        ev = reach["evaluations"]
        row.update(reached=f"{reach['reached']}/{reach['runs']}", reach_mean=ev["mean"],
                   reach_min=ev["min"], reach_max=ev["max"])
    return row
