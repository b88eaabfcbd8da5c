"""The PyBrain pendulum (docs/research/pendulum.md): constants, Coulomb friction against
MuJoCo, swing count, and the traced-constant rollouts of the Fig. 7 map."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe.tasks import pendulum as pend
from jpgpe.tasks.pendulum import physics, simulators
from jpgpe.tasks.pendulum import traced_constants as tc
from jpgpe.tasks.pendulum.task import pybrain_pendulum

# controllers that stick, swing and spin under the PyBrain scaling
WEIGHTS = np.array([[3.0, -7.0, 4.0], [0.5, 0.0, 20.0], [1.0, 0.0, 60.0], [2.0, 19.0, 18.0]])


def test_pybrain_constants_and_mjcf():
    p = physics.PYBRAIN_POLE
    assert p.mass == pytest.approx(0.2 * 2.0 * 0.2)  # box of density 1
    assert p.inertia == pytest.approx(0.1069333333, abs=1e-9)  # acrobot.xode about the pivot
    assert p.gravity_torque == pytest.approx(0.7848)
    task = pybrain_pendulum()
    assert task.u_max == pytest.approx(physics.PYBRAIN_U_MAX)
    assert (task.num_steps, task.coulomb, task.damping) == (1001, 0.05, 0.0)
    assert (task.angle_scale, task.velocity_scale) == (1 / np.pi, 1 / 20)
    import mujoco

    m = task.mj_model()
    assert m.dof_frictionloss[0] == 0.05 and m.body_mass[1] == pytest.approx(0.08)
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((1, 1))
    mujoco.mj_fullM(m, d, full)
    assert full[0, 0] == pytest.approx(p.inertia, rel=1e-12)
    # the point pole's model keeps its constraints off
    assert "constraint=\"disable\"" in pend.Pendulum().mjcf


def test_the_maps_pybrain_variant_is_the_librarys_pybrain_pendulum():
    """One definition: the map's PyBrain variant (experiments.paper), the Fig. 7/8 default
    model and jpgpe's pybrain_pendulum() are the same pendulum."""
    from experiments import paper
    from experiments.studies import fig7_design

    v = paper.pendulum_variant("pybrain")
    assert fig7_design.select("pybrain") == [v]
    assert (v["pole"], v["u_max"], v["coulomb"], v["damping"], v["scaling"], v["num_steps"]) == (
        "pybrain", physics.PYBRAIN_U_MAX, physics.PYBRAIN_COULOMB, 0.0, "pybrain",
        physics.PYBRAIN_NUM_STEPS)
    assert paper.pendulum_task(paper.DEFAULT_PENDULUM_MODEL) == pybrain_pendulum()
    assert paper.pendulum_task("ours") == pend.Pendulum()


def test_coulomb_closed_form_sticks_and_slips():
    inv, dt, f = 2.0, 0.01, 0.05
    stick = simulators.coulomb_friction(jnp.array([0.0009, -0.001]), f, dt, inv)
    assert np.all(np.asarray(stick) == 0.0)  # |stop torque| = |v| / (dt inv) <= 0.05
    slip = simulators.coulomb_friction(jnp.array([0.5, -0.5]), f, dt, inv)
    np.testing.assert_allclose(slip, [0.5 - dt * f * inv, -0.5 + dt * f * inv], rtol=1e-6)


def _mujoco_c(task, weights):
    """``(qpos, qvel)`` ``(P, T)`` of ``mj_step`` under the task's controller (float64)."""
    import mujoco

    m = task.mj_model()
    d = mujoco.MjData(m)
    out = np.zeros((2, len(weights), task.num_steps))
    for i, w in enumerate(weights):
        mujoco.mj_resetData(m, d)
        for t in range(task.num_steps):
            a = float(physics.wrap_angle(d.qpos[0])) * task.angle_scale
            d.ctrl[0] = np.tanh(w[0] + w[1] * a + w[2] * d.qvel[0] * task.velocity_scale)
            mujoco.mj_step(m, d)
            out[:, i, t] = d.qpos[0], d.qvel[0]
    return out


def test_coulomb_twin_matches_mujoco_frictionloss():
    """Float64, 400 steps: within 1e-5 rad of MuJoCo C (its friction constraint is soft,
    impedance 0.9999: observed 5e-7 rad at 300 steps, 2e-5 at 1001; MJX matched C to 4e-12),
    the same returns, and the twin sticks (omega = 0 exactly) where MuJoCo nearly does."""
    with jax.enable_x64(True):
        task = pybrain_pendulum(simulator="analytic", dtype=jnp.float64, num_steps=400)
        twin = {k: np.asarray(v) for k, v in task.trajectories(WEIGHTS).items()}
    qpos, qvel = _mujoco_c(task, WEIGHTS)
    assert np.abs(twin["qpos"] - qpos).max() < 1e-5
    zone = physics.distance_from_upright(qpos) < physics.REWARD_ZONE
    np.testing.assert_array_equal(twin["reward"].sum(1), np.asarray(zone).sum(1))
    stuck = twin["omega"] == 0.0
    assert stuck.any() and (stuck == (np.abs(qvel) < 1e-4)).mean() > 0.99


def test_bang_bang_needs_three_reversals_at_the_pybrain_motor():
    kw = dict(inertia=physics.PYBRAIN_POLE.inertia, coulomb=physics.PYBRAIN_COULOMB,
              gravity_torque=physics.PYBRAIN_POLE.gravity_torque)
    assert physics.pumping_reversals(physics.PYBRAIN_U_MAX, **kw) == 3
    assert physics.pumping_reversals(0.2255, **kw) == 4  # the band is [0.22579, 0.28028]
    assert physics.pumping_reversals(0.2806, **kw) == 2
    assert physics.pumping_reversals(0.25, **{**kw, "coulomb": 0.0}) == 2  # friction matters


def test_traced_variants_match_the_task():
    """One batch of mixed variants through :func:`traced_constants.returns` = each task's twin."""
    tasks = [pybrain_pendulum(simulator="analytic", num_steps=300),
             pend.Pendulum(simulator="analytic", num_steps=500)]
    vs = [tc.make_variant("pybrain", physics.PYBRAIN_U_MAX, coulomb=0.05, scaling="pybrain",
                          num_steps=300),
          tc.make_variant("point", physics.torque_limit(0.25), damping=0.01, num_steps=500)]
    w = jnp.asarray(np.concatenate([WEIGHTS, WEIGHTS * [1, 0.2, 0.2]]), jnp.float32)
    batch = tc.stack([vs[0]] * 4 + [vs[1]] * 4)
    ret, last = jax.jit(lambda v, w: tc.returns(v, w, 500))(batch, w)
    for i, task in enumerate(tasks):
        tr = task.trajectories(w[4 * i:4 * i + 4])
        np.testing.assert_array_equal(ret[4 * i:4 * i + 4], np.asarray(tr["reward"]).sum(1))
        np.testing.assert_allclose(last[4 * i:4 * i + 4], np.asarray(tr["qpos"])[:, -1],
                                   rtol=1e-6, atol=1e-5)


def test_fig7_map_quick(tmp_path):
    """The map script end to end at --quick size on the PyBrain variant: files, counts."""
    import json

    from experiments.studies import fig7_design, fig7_map

    fig7_map.main(["--quick", "--variants", "pybrain", "--algorithms", "pgpe,sys_mpgpe_k2",
                   "--fig8-grid", "0", "--no-progress", "--out", str(tmp_path)])
    for name in ("runs.npz", "cells.csv", "summary.json", "map.png", "fig7.png",
                 "manifest.json"):
        assert (tmp_path / name).is_file(), name
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["totals"]["variants_run"] == 1 and len(s["cells"]) == 2 and len(s["verdicts"]) == 1
    assert s["cells"][0]["variant"] == fig7_design.PYBRAIN_VARIANT
    d = np.load(tmp_path / "runs.npz")
    assert d["centre"].shape == (2 * 2, 3) and d["centre_curve"].shape == (4, 4)
    assert d["sys_mpgpe_k2_means"].shape == (2, 2, 3)
    both = fig7_map.main(["--combine", f"{tmp_path},{tmp_path}", "--out", str(tmp_path / "c")])
    assert both["totals"]["variants_run"] == 1 and (tmp_path / "c" / "map.png").is_file()


def test_fig7_map_keys_do_not_depend_on_the_selection():
    """A run's key is its cell's and run's, whatever else is selected (pre-registration §3)."""
    import jax

    from experiments.studies import fig7_map, fig7_map_run

    v = fig7_map.select("pybrain")
    every = fig7_map_run.make_groups(v, fig7_map.ALGORITHMS, lambda *a: None, 3, 0)
    one = fig7_map_run.make_groups(v, fig7_map.ALGORITHMS, lambda *a: None, 2, 0,
                                   keep={"sys_mpgpe_k5"})
    np.testing.assert_array_equal(jax.random.key_data(one[0].keys),
                                  jax.random.key_data(every[3].keys[:2]))


def test_fig7_map_later_runs_have_the_registered_keys():
    """``first_run`` selects runs first_run.. of each cell with the keys a larger run has."""
    import jax

    from experiments.studies import fig7_map, fig7_map_run

    v = fig7_map.select("0,14")
    every = fig7_map_run.make_groups(v, fig7_map.ALGORITHMS, lambda *a: None, 3, 0)
    later = fig7_map_run.make_groups(v, fig7_map.ALGORITHMS, lambda *a: None, 2, 0,
                                     first_run=1)
    for e, g in zip(every, later):
        np.testing.assert_array_equal(g.run_index, [1, 2, 1, 2])
        np.testing.assert_array_equal(jax.random.key_data(g.keys),
                                      jax.random.key_data(e.keys[np.array([1, 2, 4, 5])]))


def test_fig7_map_merge_of_split_runs_is_the_whole_run(tmp_path):
    """Runs 0 and 1 run apart (``--first-run``) and merged give the 2-run map's arrays and
    counts; merging a folder with itself is refused."""
    import json

    import pytest

    from experiments.studies import fig7_map

    common = ["--quick", "--variants", "pybrain", "--algorithms", "pgpe,sys_mpgpe_k2",
              "--fig8-grid", "0", "--no-progress"]
    for name, extra in (("whole", ["--runs", "2"]), ("first", ["--runs", "1"]),
                        ("second", ["--runs", "1", "--first-run", "1"])):
        fig7_map.main(common + extra + ["--out", str(tmp_path / name)])
    merged = fig7_map.main(["--merge", f"{tmp_path / 'first'},{tmp_path / 'second'}",
                            "--out", str(tmp_path / "merged")])
    whole = json.loads((tmp_path / "whole" / "summary.json").read_text())
    assert merged["cells"] == whole["cells"] and merged["cells"][0]["runs"] == 2
    assert (tmp_path / "merged" / "manifest.json").is_file()
    a = np.load(tmp_path / "whole" / "runs.npz")
    parts = [np.load(tmp_path / n / "runs.npz") for n in ("first", "second")]
    order = np.lexsort((np.concatenate([p["run_index"] for p in parts]),
                        np.concatenate([p["group"] for p in parts])))
    for key in ("centre", "centre_return", "best_return", "centre_curve"):
        np.testing.assert_array_equal(np.concatenate([p[key] for p in parts])[order], a[key])
    with pytest.raises(ValueError, match="more than once"):
        fig7_map.main(["--merge", f"{tmp_path / 'first'},{tmp_path / 'first'}",
                       "--out", str(tmp_path / "twice")])
    assert not (tmp_path / "merged" / "mjx_check.json").exists()  # no checks, none merged
    for name, mjx_up in (("first", 1), ("second", 0)):  # MJX checks of the two halves
        cells = json.loads((tmp_path / name / "summary.json").read_text())["cells"]
        checks = [{"variant": c["variant"], "algorithm": c["algorithm"], "runs": c["runs"],
                   "twin_balancing": c["centre_balancing"], "twin_spinning": c["centre_spinning"],
                   "mjx_balancing": c["centre_balancing"] + mjx_up * (c["algorithm"] == "pgpe"),
                   "mjx_spinning": c["centre_spinning"], "label_agreement": 1.0 - mjx_up * (
                       c["algorithm"] == "pgpe")} for c in cells]
        (tmp_path / name / "mjx_check.json").write_text(json.dumps({"cells": checks}))
    fig7_map.main(["--merge", f"{tmp_path / 'first'},{tmp_path / 'second'}",
                   "--out", str(tmp_path / "merged")])
    check = json.loads((tmp_path / "merged" / "mjx_check.json").read_text())
    by = {c["algorithm"]: c for c in check["cells"]}
    assert by["pgpe"]["runs"] == 2 and by["pgpe"]["mjx_balancing"] == (
        by["pgpe"]["twin_balancing"] + 1) and by["pgpe"]["label_agreement"] == 0.5
    assert check["label_agreement_overall"] == 0.75 and check["runs"] == 4
    checks[0]["twin_balancing"] += 1  # a check of other runs than the merged ones
    (tmp_path / "second" / "mjx_check.json").write_text(json.dumps({"cells": checks}))
    with pytest.raises(ValueError, match="do not cover"):
        fig7_map.main(["--merge", f"{tmp_path / 'first'},{tmp_path / 'second'}",
                       "--out", str(tmp_path / "merged_other")])


def test_primary_count_only_over_variants_at_the_registered_runs():
    """§7: a variant counts towards "X of N with 30 runs" only when all five cells have 30."""
    from experiments.studies import fig7_map_report as report

    rows = [{"variant": v, "algorithm": g, "runs": 10 if (v == "b" and g == "pgpe") else 30}
            for v in ("a", "b") for g in report.GROUPS]
    ver = [{"variant": v, "algorithm": "sys_mpgpe_k10", "contrast": True} for v in ("a", "b")]
    got = report.at_registered_runs(rows, ver)
    assert (got["variants"], got["names"], got["contrast_variants"]) == (1, ["a"], ["a"])


def test_merged_mjx_check_recomputes_the_verdicts_with_mjx_labels(tmp_path):
    """A cell whose MJX labels would undo the twin's contrast is listed as changed."""
    import json

    from experiments.studies import fig7_map_mjx
    from experiments.studies import fig7_map_report as report

    counts = {"pgpe": (0, 30), **{g: (26, 0) for g in report.GROUPS[1:]}}
    rows = [{"variant": "v", "algorithm": g, "runs": 30, "centre_balancing": b,
             "centre_spinning": s} for g, (b, s) in counts.items()]
    cells = [{"variant": "v", "algorithm": g, "runs": 30, "twin_balancing": b,
              "twin_spinning": s, "mjx_balancing": 5 if g == "sys_mpgpe_k10" else b,
              "mjx_spinning": s, "label_agreement": 0.3 if g == "sys_mpgpe_k10" else 1.0}
             for g, (b, s) in counts.items()]
    (tmp_path / "mjx_check.json").write_text(json.dumps({"cells": cells}))
    check = fig7_map_mjx.merged_check([tmp_path], rows)
    assert all(x["contrast"] for x in report.verdicts(rows))
    assert [(x["algorithm"], x["contrast"]) for x in check["verdicts_changed_under_mjx"]] == [
        ("sys_mpgpe_k10", False)]
    assert fig7_map_mjx.merged_check([tmp_path / "none"], rows) is None
