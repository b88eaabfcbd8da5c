"""The registered checks of the factor floor's default (experiments.studies.default_floor)."""
import csv

import pytest

from experiments.studies import default_floor as df

COLS = ("algorithm", "sigma_rule", "floor", "normaliser", "baseline", "init_sigma", "alpha",
        "direction", "final_quality_median", "reached")


def _write(folder, quality, mpgpe=(8, 0.99, 8, 0.99)):
    rows = []
    for alpha in ("fig2", "standard"):
        for d in ("max", "min"):
            for floor in ("-1", "none"):
                rows.append(("SysMPGPE", "pos", floor, "best", "after", "cell", alpha, d,
                             quality[floor][alpha, d], 0))
                # a non-default reading with other numbers: must be ignored
                rows.append(("SysMPGPE", "all", floor, "best", "after", "cell", alpha, d, 0.1, 0))
    rm1, qm1, rno, qno = mpgpe
    rows += [("MPGPE", "pos", "-1", "best", "after", "cell", "fig2", "max", qm1, rm1),
             ("MPGPE", "pos", "none", "best", "after", "cell", "fig2", "max", qno, rno)]
    with open(folder / "cells.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLS)
        w.writerows(rows)


def _quality(no_floor_std_max):
    combos = [("fig2", "max"), ("fig2", "min"), ("standard", "max"), ("standard", "min")]
    q = {"-1": {c: 0.9 for c in combos}, "none": {c: 0.9 for c in combos}}
    q["none"]["standard", "max"] = no_floor_std_max
    return q


@pytest.mark.parametrize("std_max, want", [(0.95, "holds"), (0.9 - 0.0005, "holds"),
                                           (0.9 - 0.002, "fails")])
def test_check_a_compares_the_default_reading_with_a_tie_margin(tmp_path, std_max, want):
    _write(tmp_path, _quality(std_max))
    a, b = df.check_rastrigin(df._pilot_cells(tmp_path))
    assert a["verdict"] == want and b["verdict"] == "holds"
    assert len(a["cells"]) == 4


@pytest.mark.parametrize("mpgpe, want", [((8, 0.99, 7, 0.99), "holds"), ((8, 0.99, 6, 0.99), "fails"),
                                         ((8, 0.99, 8, 0.975), "fails"), ((2, 0.9, 9, 1.0), "holds")])
def test_check_b_allows_one_run_and_a_quality_margin(tmp_path, mpgpe, want):
    _write(tmp_path, _quality(0.95), mpgpe)
    assert df.check_rastrigin(df._pilot_cells(tmp_path))[1]["verdict"] == want


def test_missing_pilot_is_undecided(tmp_path):
    a, b = df.check_rastrigin(df._pilot_cells(tmp_path))
    assert a["verdict"] == b["verdict"] == "undecided"


def test_quick_run_writes_everything(tmp_path):
    s = df.main(["--quick", "--no-progress", "--out", str(tmp_path), "--pilot", str(tmp_path / "none")])
    assert s["decision"] == "undecided" and s["c"]["verdict"] in ("holds", "fails")
    assert set(s["c"]["per_k"]) == {"K=5", "K=10"}
    assert {"arms.csv", "summary.json", "default_floor.png", "manifest.json"} <= {
        p.name for p in tmp_path.iterdir()}


def test_sphere_check_runs_every_arm(tmp_path):
    s = df.main(["--sphere", "--quick", "--no-progress", "--out", str(tmp_path)])
    assert [(r["strategy"], r["floor"]) for r in s["sphere"]] == [
        (label, f) for label, _, _ in df.SPHERE_ARMS for f in ("-1", "none")]
    assert all(r["median_gap"] >= 0 for r in s["sphere"]) and (tmp_path / "sphere.json").exists()
