"""The motor sweep (docs/research/motor_sweep.md): its torques span the registered band, every
cell runs and is judged by the map's criterion, and a chunked run resumes."""
from __future__ import annotations

import csv
import json

import jax
import numpy as np
import pytest

from experiments import paper
from experiments.studies import fig7_map_report as map_report, fig7_map_run
from experiments.studies.fig7_design import ALGORITHMS
from experiments.studies import motor_sweep, motor_sweep_report as report
from jpgpe.tasks.pendulum import physics

TINY = ["--quick", "--runs", "1", "--evaluations", "40", "--log-points", "2", "--no-progress"]


def test_the_band_is_the_maps_computation():
    """The map's PyBrain-pole motors are the bands' midpoints (fig7_map.md §1), and the
    sweep's band is the registered [0.22579, 0.28028] N m."""
    for friction, motor in paper.FIG7_PYBRAIN_MOTORS.items():
        lo, hi = paper.reversal_band("pybrain", friction)
        assert round((lo + hi) / 2, 3) == motor, friction
    lo, hi = motor_sweep.band()
    assert (round(lo, 5), round(hi, 5)) == (0.22579, 0.28028)


def test_the_torques_span_the_band_evenly():
    lo, hi = motor_sweep.band()
    u = motor_sweep.torques()
    assert len(u) >= 5 and lo <= u[0] < lo + 1e-3 and hi - 1e-3 < u[-1] <= hi
    np.testing.assert_allclose(np.diff(u), (u[-1] - u[0]) / (len(u) - 1), rtol=1e-9)
    assert u[report.MAP_TORQUE] == physics.PYBRAIN_U_MAX  # the map's motor in the middle
    base = paper.pendulum_variant("pybrain")
    pole = physics.POLES[base["pole"]]
    for t, v in enumerate(motor_sweep.design()):
        assert v["index"] == 32 + t and v["u_max"] == u[t]
        assert {k: v[k] for k in base if k not in ("index", "name", "u_max")} == {
            k: base[k] for k in base if k not in ("index", "name", "u_max")}
        assert physics.pumping_reversals(v["u_max"], inertia=pole.inertia,
                                         gravity_torque=pole.gravity_torque,
                                         coulomb=v["coulomb"]) == 3
    # the map's key rule, run i of cell 5 (32 + t) + a: here t = 4, K = 5 (a = 3), runs 0, 1
    group, = fig7_map_run.make_groups([v], ALGORITHMS, lambda *a: None, 2, 0,
                                      keep={"sys_mpgpe_k5"})
    cell = jax.random.fold_in(jax.random.key(0), 5 * (32 + 4) + 3)
    np.testing.assert_array_equal(jax.random.key_data(group.keys), np.stack(
        [jax.random.key_data(jax.random.fold_in(cell, i)) for i in (0, 1)]))


def synthetic_cells(counts, runs=30):
    """Cells whose runs give the counts {(torque, slug): (balancing, spinning)}: balancing
    returns 251 >= T/4 = 250.25, the others 250 (not balancing); spinning ends at 4 pi."""
    cells = {}
    for (t, slug), (bal, spin) in counts.items():
        ret = np.where(np.arange(runs) < bal, 251.0, 250.0)
        qpos = np.where((np.arange(runs) >= bal) & (np.arange(runs) < bal + spin), 4 * np.pi,
                        0.0)
        arrays = {"run_index": np.arange(runs), "centre_return": ret, "centre_final_qpos": qpos,
                  "best_return": ret, "final_mean_sample_return": ret}
        cells[t, slug] = arrays, {}
    return cells


def test_the_verdict_is_the_maps_criterion(tmp_path):
    """At the criterion's edges (SyS >= 20 of 30, PGPE <= 10 and spinning >= 15, return
    >= T/4): contrast C, direction only d, reversed R, per torque and in the reach."""
    edges = {0: ((20, 0), (10, 15)), 1: ((19, 0), (10, 15)), 2: ((20, 0), (11, 15)),
             3: ((20, 0), (10, 14)), 4: ((0, 0), (10, 15))}
    counts = {}
    for t, (sys, pgpe) in edges.items():
        counts.update({(t, g): pgpe for g in report.GROUPS})  # K = 2, 3, 5: no verdict
        counts[t, "sys_mpgpe_k10"] = sys
    summary = report.report(tmp_path, motor_sweep.design(), motor_sweep.band(),
                            synthetic_cells(counts))
    marks = [r["sys_mpgpe_k10_verdict"] for r in summary["torques"]]
    assert marks == ["C", "d", "d", "d", "R"]
    assert summary["verdicts"] == map_report.verdicts(summary["cells"])
    assert summary["at_registered_runs"] and summary["reach"]["contrast_at"] == [0]
    assert summary["reach"]["reading"] == "not replicated at the map's torque"
    assert summary["reach"]["reversed_at"] == [4]
    with open(tmp_path / "torques.csv") as f:
        assert len(list(csv.DictReader(f))) == 5


@pytest.mark.parametrize("holds, reading", [
    ([0, 1, 2, 3, 4], "the result reaches across the band"), ([1, 2], "part of the band"),
    ([2], "only at the map's torque"), ([], "not replicated at the map's torque")])
def test_the_registered_reach(holds, reading):
    variants = motor_sweep.design()
    ver = [{"variant": v["name"], "algorithm": "sys_mpgpe_k5", "contrast": t in holds,
            "direction": t in holds, "reversed": False} for t, v in enumerate(variants)]
    got = report.reach(ver, variants)
    assert got["reading"] == reading and got["contrast_at"] == holds
    assert got["k_with_contrast_at_every_torque"] == (["sys_mpgpe_k5"] if len(holds) == 5 else [])


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """The whole sweep at tiny sizes, its 25 cells in one compiled loop."""
    out = tmp_path_factory.mktemp("sweep")
    return out, motor_sweep.main(TINY + ["--out", str(out), "--loop-cells", "25"])


def test_every_cell_runs_and_is_judged_by_the_maps_code(tiny_sweep):
    out, summary = tiny_sweep
    variants = motor_sweep.design(True)
    assert summary["cells_done"] == summary["cells_total"] == 25
    assert summary["torques_nm"] == motor_sweep.torques() and summary["reach"] is not None
    assert not summary["at_registered_runs"]  # 1 run per cell, not the registered 30
    d = report.arrays_of(motor_sweep.read_cells(out, variants), variants)
    rows = map_report.cell_rows(d, variants)
    assert len(rows) == 25 and all(r["runs"] == 1 for r in rows)
    assert summary["cells"] == rows and summary["verdicts"] == map_report.verdicts(rows)
    for name in ("summary.json", "torques.csv", "balancing_vs_torque.png", "manifest.json"):
        assert (out / name).is_file(), name


def fake_loop(ran):
    """A stand-in for :func:`motor_sweep.run_loop` that records its cells (no JAX)."""
    def run_loop(cells, args):
        ran.append([(v["torque_index"], slug) for v, slug in cells])
        n = args.runs
        arrays = {"run_index": np.arange(n), "centre": np.zeros((n, 3)),
                  "best_params": np.zeros((n, 3)), **{k: np.zeros(n) for k in (
                      "centre_return", "centre_final_qpos", "best_return",
                      "final_mean_sample_return")}}
        return {(v["index"], slug): arrays for v, slug in cells}, {"run_s": 0.0}
    return run_loop


def test_a_chunked_run_resumes_at_the_unfinished_cells(tiny_sweep, tmp_path, monkeypatch):
    """With two cells' files removed, each call runs only unfinished cells (``--max-cells``
    at a time), leaves the finished files as they were, and a file of another protocol
    stops the call."""
    import shutil

    out = tmp_path / "sweep"
    shutil.copytree(tiny_sweep[0], out)
    variants = motor_sweep.design(True)
    gone = [(0, "pgpe"), (3, "sys_mpgpe_k5")]
    for t, slug in gone:
        motor_sweep.cell_path(out, variants[t], slug).unlink()
    before = {p.name: p.read_bytes() for p in (out / "cells").iterdir()}
    ran = []
    monkeypatch.setattr(motor_sweep, "run_loop", fake_loop(ran))
    args = TINY + ["--out", str(out)]
    assert motor_sweep.main(args + ["--max-cells", "1"])["cells_done"] == 24
    assert motor_sweep.main(args)["cells_done"] == 25
    assert motor_sweep.main(args)["cells_done"] == 25  # nothing left to run
    assert ran == [[gone[0]], [gone[1]]]
    assert all((out / "cells" / name).read_bytes() == b for name, b in before.items())
    with pytest.raises(SystemExit, match="another protocol"):
        motor_sweep.main(args + ["--runs", "2"])
