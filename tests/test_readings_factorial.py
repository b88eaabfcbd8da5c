"""experiments.studies.readings_factorial (issue 15): the registered design, the criteria on
hand-made cells, the time guard, and one tiny real batch."""
from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.studies import readings_factorial as rf

N = 200
TOP = 40.35329 * N  # the Rastrigin maximum at 200-D


def test_the_registered_design():
    cells = rf.design()
    assert len(cells) == 480 and [c.index for c in cells] == list(range(480))
    count = lambda **kw: sum(all(getattr(c, k) == v for k, v in kw.items()) for c in cells)  # noqa: E731
    assert (count(algorithm="SysMPGPE"), count(algorithm="PGPE"), count(algorithm="MPGPE")) == (192, 96, 192)
    assert {c.init_sigma for c in cells if c.algorithm == "PGPE"} == {"-"}
    assert len({c.reading for c in cells if c.algorithm != "PGPE"}) == 48
    tiers = [b[0].tier for b in rf.batches(cells)]
    assert tiers == sorted(tiers) and tiers.count("A") == 24
    assert sum(len(b) for b in rf.batches(cells)) == 480
    first = rf.batches(cells)[0]
    assert first[0].algorithm == "PGPE" and len(first) == 12  # F x M x α in one call
    assert all(len({c.alpha for c in b}) == 1 for b in rf.batches(cells) if b[0].algorithm == "MPGPE")


def _records(reading, values):
    """Hand-made cells of one reading: ``values[(alg, alpha, dir)] = (final f per run, q20k, q50k)``."""
    recs, finals = [], {}
    for i, ((alg, alpha, d), (f, q20, q50)) in enumerate(values.items()):
        s, fl, m, b, init = reading
        f = np.asarray(f, np.float64)
        q = f / TOP if d == "max" else 1 - f / TOP
        recs.append(dict(index=i, algorithm=alg, sigma_rule=s, floor=fl, normaliser=m, baseline=b,
                         init_sigma="-" if alg == "PGPE" else init, alpha=alpha, direction=d,
                         runs=f.size, reached=int((q >= 0.999).sum()),
                         final_quality_median=float(np.median(q)), reach_evaluations_median=1e5,
                         quality_at_20000=q20, quality_at_50000=q50))
        finals[i] = f
    return recs, finals


PAPER_LIKE = {  # numbers that satisfy every registered criterion
    ("SysMPGPE", "fig2", "max"): ([TOP] * 100, 0.80, 0.90),
    ("PGPE", "fig2", "max"): ([0.78 * TOP] * 100, 0.72, 0.75),
    ("MPGPE", "fig2", "max"): ([0.97 * TOP] * 100, 0.60, 0.70),
    ("SysMPGPE", "standard", "min"): ([20.0] * 100, 0, 0),
    ("PGPE", "standard", "min"): ([30.0] * 100, 0, 0),
    ("SysMPGPE", "standard", "max"): ([0.90 * TOP] * 100, 0, 0),
    ("PGPE", "standard", "max"): ([0.74 * TOP] * 100, 0, 0),
}
READING = ("pos", "-1", "best", "after", "cell")


def _row(values):
    out = rf.analyse(*_records(READING, values), N)
    (row,) = [r for r in out["readings"] if tuple(r[k] for k in (
        "sigma_rule", "floor", "normaliser", "baseline", "init_sigma")) == READING]
    return row, out


def test_criteria_on_hand_made_cells():
    row, out = _row(PAPER_LIKE)
    assert [row[k] for k in ("fig2", "slow_start", "fig3", "fig4", "all")] == ["pass"] * 5
    assert out["counts"]["all"]["undecided"] == 47  # the other readings have no cells
    for key, change, criterion in [
            (("SysMPGPE", "fig2", "max"), ([TOP] * 89 + [0.9 * TOP] * 11, 0.8, 0.9), "fig2"),
            (("MPGPE", "fig2", "max"), ([TOP] * 11 + [0.9 * TOP] * 89, 0.6, 0.7), "fig2"),
            (("MPGPE", "fig2", "max"), ([0.97 * TOP] * 100, 0.75, 0.7), "slow_start"),  # above PGPE
            (("PGPE", "standard", "min"), ([41.0] * 100, 0, 0), "fig3"),               # worse than ES
            (("PGPE", "standard", "min"), ([0.5] * 100, 0, 0), "fig3"),                # 40x apart
            (("PGPE", "standard", "max"), ([0.77 * TOP] * 100, 0, 0), "fig4")]:         # beats ES
        row, _ = _row({**PAPER_LIKE, key: change})
        assert row[criterion] == "fail" and row["all"] == "fail", (key, criterion)
    # a median just above 0.8111 with half the runs below it: holds, but marginal
    q = [0.80 * TOP] * 49 + [0.82 * TOP] * 51
    row, _ = _row({**PAPER_LIKE, ("SysMPGPE", "standard", "max"): (q, 0, 0)})
    assert row["fig4"] == "marginal" and row["all"] == "marginal"
    values = dict(PAPER_LIKE)
    del values[("MPGPE", "fig2", "max")]
    row, _ = _row(values)
    assert row["fig2"] == row["slow_start"] == "undecided" and row["fig3"] == "pass"


def test_time_guard_runs_nothing_and_still_writes_the_files(tmp_path):
    s = rf.main(["--time-budget", "1", "--first-batch-s", "5", "--out", str(tmp_path),
                 "--no-progress"])
    assert s["cells_run"] == 0 and len(s["cells_not_run"]) == 480
    assert s["criteria_counts"]["all"]["undecided"] == 48
    assert {"summary.json", "readings.csv", "manifest.json"} <= {p.name for p in tmp_path.iterdir()}


def test_one_tiny_batch(tmp_path):
    """Two cells of one call: each cell gets its own F/M/α and its runs' numbers."""
    cells = [c for c in rf.batches(rf.design())[8] if c.alpha == "fig2"][:2]  # SyS-MPGPE: m best, known
    args = rf.build_parser().parse_args(["--out", str(tmp_path)])
    args.dims, args.runs, args.evaluations, args.log_points, args.unroll = 3, 2, 40, 4, 1
    recs, info = rf.run_batch(cells, {}, args)
    assert [r["index"] for r in recs] == [c.index for c in cells]
    assert info["runs"] == 4 and info["updates"] == 20
    assert all(r["runs"] == 2 and 0.0 <= r["fraction_reached"] <= 1.0 for r in recs)
    assert set(info["curves"]) == {c.index for c in cells}
    hp = rf.batch_hyperparams(rf.build_strategy(cells[0], 3), cells, 2, 3)
    want_m = [np.nan if c.normaliser != "known" else (40.35329 * 3 if c.direction == "max" else 0.0)
              for c in cells for _ in range(2)]
    np.testing.assert_allclose(hp.max_reward, want_m, rtol=1e-6)
    rf.write_cells(tmp_path, recs, info["curves"], info["evaluations"])
    back, finals = rf.load_cells(tmp_path)
    assert [r["index"] for r in back] == [c.index for c in cells] and set(finals) == set(info["curves"])
    assert back[0]["algorithm"] == cells[0].algorithm and back[0]["floor"] == cells[0].floor
    assert back == sorted(recs, key=lambda r: r["index"])  # the CSV round trip loses nothing


@pytest.mark.parametrize("normaliser, decay", [("best", 1.0), ("decay", rf.DECAY_M)])
def test_the_normaliser_levels_set_the_decay(normaliser, decay):
    cell = rf.Cell(0, "SysMPGPE", "pos", "-1", normaliser, "before", "wide", "fig2", "min")
    s = rf.build_strategy(cell, 4)
    assert s.baseline_update == "before" and s.init_std == pytest.approx(2 * 1.024 / 2 ** 0.5)
    hp = rf.batch_hyperparams(s, [cell], 3, 4)
    np.testing.assert_allclose(hp.max_reward_decay, [decay] * 3)
    np.testing.assert_allclose(hp.lr_mu, [0.0125] * 3)
    assert np.all(np.isnan(hp.max_reward))



def test_fewer_runs_are_the_first_registered_runs():
    """A pilot at 10 runs per cell runs the registered runs 0-9: a cell's keys with 10 runs are
    the first 10 of its keys with 100 (JAX's partitionable threefry split is a counter)."""
    import jax

    cells = rf.design()[:3]
    ten = jax.random.key_data(rf.batch_keys(0, cells, 10))
    hundred = jax.random.key_data(rf.batch_keys(0, cells, 100))
    for j in range(len(cells)):
        np.testing.assert_array_equal(ten[10 * j:10 * (j + 1)], hundred[100 * j:100 * j + 10])


def test_analysing_again_keeps_the_runs_wall_time(tmp_path):
    import time

    rf.main(["--time-budget", "1", "--first-batch-s", "5", "--out", str(tmp_path), "--no-progress"])
    first = json.loads((tmp_path / "manifest.json").read_text())["wall_s"]
    time.sleep(1.5)
    rf.main(["--analyse", str(tmp_path)])
    assert json.loads((tmp_path / "manifest.json").read_text())["wall_s"] == first
