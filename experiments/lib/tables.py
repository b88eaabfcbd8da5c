"""Plain-text tables of dict rows, shared by the experiments and the benchmarks.

    from experiments.lib import tables
    print(tables.format_table(rows, ["algorithm", "runs", "final_best"]))
    tables.print_table(rows, title="Fig. 2")
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence


def fmt(value: Any) -> str:
    """A table cell: ``-`` for None and non-finite floats, 4 significant digits, else str."""
    if value is None:
        return "-"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"
    return str(value)


def format_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None, *,
                 align: str = "left") -> str:
    """A plain-text table of dict rows.

    Args:
      rows: one mapping per row; a missing key is an empty cell (``-``).
      columns: the columns, in order (default: the union of the rows' keys, first seen
        first).
      align: ``"left"`` or ``"right"`` (numbers line up on the right).
    """
    rows = list(rows)
    if not rows:
        return "(no rows)"
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    if align not in ("left", "right"):
        raise ValueError(f"align must be 'left' or 'right', got {align!r}")
    pad = str.ljust if align == "left" else str.rjust
    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(pad(c, w) for c, w in zip(columns, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(pad(v, w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def print_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
                title: str | None = None, *, align: str = "left") -> str:
    """Print :func:`format_table` (after a ``== title`` line, if given); returns the text."""
    text = format_table(rows, columns, align=align)
    if title:
        text = f"\n== {title}\n{text}"
    print(text, flush=True)
    return text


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
