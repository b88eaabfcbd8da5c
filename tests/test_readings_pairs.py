"""The readings factorial's paired factor comparison (experiments.studies.readings_pairs)."""
import csv

import numpy as np
import pytest

from experiments.studies import readings_pairs as rp


def cell(floor, normaliser, quality, direction="max"):
    return {"algorithm": "MPGPE", "alpha": "standard", "direction": direction,
            "sigma_rule": "pos", "floor": floor, "normaliser": normaliser, "baseline": "after",
            "init_sigma": "cell", "final_quality_median": quality}


def test_pairs_match_cells_that_differ_only_in_the_factor():
    cells = [cell("-1", "best", 0.80), cell("none", "best", 0.90),
             cell("-1", "known", 0.95), cell("none", "known", 0.93),
             cell("none", "decay", 0.99),                # no −1 partner: unpaired
             cell("-1", "best", 0.10, "min"), cell("none", "best", 0.20, "min")]
    got = {r["direction"]: r for r in rp.compare(cells, "floor", "-1", "none")}
    assert (got["max"]["pairs"], got["max"]["none_better"], got["max"]["-1_better"]) == (2, 1, 1)
    assert got["max"]["median_-1"] == pytest.approx(0.875)
    assert got["max"]["median_none"] == pytest.approx(0.915)
    assert (got["min"]["pairs"], got["min"]["none_better"]) == (1, 1)
    with pytest.raises(ValueError, match="factor must be one of"):
        rp.pairs(cells, "alpha", "fig2", "standard")


def test_cli_reads_a_folder(tmp_path):
    cells = [dict(cell(f, "best", q), index=i, tier="C", runs=10)
             for i, (f, q) in enumerate((("-1", 0.5), ("none", 0.6)))]
    with open(tmp_path / "cells.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(cells[0]))
        w.writeheader()
        w.writerows(cells)
    np.savez(tmp_path / "runs.npz", cell_index=np.arange(2), final_f=np.zeros((2, 10)))
    rows = rp.main([str(tmp_path), "--factor", "floor", "--levels=-1,none"])
    assert rows[0]["none_better"] == 1
    with pytest.raises(SystemExit):
        rp.main([str(tmp_path), "--factor", "floor", "--levels=-1"])
