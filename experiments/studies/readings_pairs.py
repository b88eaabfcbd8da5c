"""Paired comparison of one factor's two levels in a readings-factorial folder.

Cells that differ only in FACTOR are paired (same algorithm, α, direction and other
factors). Per (algorithm, α, direction): the number of pairs, how many of them level B
beats level A on the cell median of final quality (the fraction of the optimum reached,
higher is better in both directions), and the median over the pairs of each level's cell
median. Exploratory: no criterion of the pre-registration uses it.

    python -m experiments.studies.readings_pairs results/readings_factorial_pilot_r10_c \\
        --factor floor --levels=-1,none
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from experiments.studies import readings_factorial as rf

GROUP = ("algorithm", "alpha", "direction")
#: the reading's factors: the design's text columns other than the group and the tier
FACTORS = tuple(c for c in rf.TEXT_COLUMNS if c not in GROUP + ("tier",))
METRIC = "final_quality_median"


def pairs(cells: list[dict], factor: str, a: str, b: str) -> list[tuple[dict, dict]]:
    """Every (level-A cell, level-B cell) that differ only in ``factor``."""
    if factor not in FACTORS:
        raise ValueError(f"factor must be one of {', '.join(FACTORS)}, got {factor!r}")
    others = [k for k in GROUP + FACTORS if k != factor]
    by = {tuple(c[k] for k in others): c for c in cells if c[factor] == b}
    return [(c, by[key]) for c in cells if c[factor] == a
            and (key := tuple(c[k] for k in others)) in by]


def compare(cells: list[dict], factor: str, a: str, b: str) -> list[dict]:
    """One row per (algorithm, α, direction) with pairs: counts and medians (module doc)."""
    groups = {}
    for ca, cb in pairs(cells, factor, a, b):
        groups.setdefault(tuple(ca[k] for k in GROUP), []).append((ca[METRIC], cb[METRIC]))
    return [{**dict(zip(GROUP, g)), "pairs": len(v),
             f"{b}_better": sum(y > x for x, y in v), f"{a}_better": sum(x > y for x, y in v),
             f"median_{a}": float(np.median([x for x, _ in v])),
             f"median_{b}": float(np.median([y for _, y in v]))}
            for g, v in sorted(groups.items())]


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path, help="a folder written by readings_factorial")
    p.add_argument("--factor", required=True, choices=FACTORS)
    p.add_argument("--levels", required=True, help="A,B: the two levels to compare")
    args = p.parse_args(argv)
    levels = args.levels.split(",")
    if len(levels) != 2:
        p.error(f"--levels takes two levels separated by a comma, got {args.levels!r}")
    cells, _ = rf.load_cells(args.folder)
    if not cells:
        p.error(f"{args.folder} holds no cells.csv")
    rows = compare(cells, args.factor, *levels)
    if not rows:
        p.error(f"no two cells of {args.folder} differ only in {args.factor} "
                f"({levels[0]} against {levels[1]})")
    for r in rows:
        print("  ".join(f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in r.items()))
    return rows


if __name__ == "__main__":
    main()
