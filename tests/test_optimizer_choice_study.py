"""The registered optimizer study (``experiments.studies.optimizer_choice``,
docs/research/optimizer.md): its step sizes, its criterion, its decision rule, its files."""
import json

import numpy as np
import pytest

from experiments.studies import optimizer_choice as oc


@pytest.mark.parametrize("task, strategy, adam, clipup", [
    ("rastrigin_max", "PGPE", (0.03695, 0.03695), (0.2613, 0.2613)),
    ("rastrigin_max", "SysMPGPE", (0.009051, 0.009051, 0.00625), (0.064, 0.064, 0.032)),
    ("ellipsoid", "PGPE", (0.5774, 0.5774), (2.041, 2.041)),
    ("ellipsoid", "SysMPGPE", (0.1414, 0.1414, 0.1), (0.5, 0.5, 0.25)),
    ("pendulum", "PGPE", (0.5774, 0.2887), (0.5, 0.25)),
    ("pendulum", "SysMPGPE", (0.1414, 0.07071, 0.025), (0.1225, 0.06124, 0.06124)),
])
def test_scaled_rates_are_the_registered_table(task, strategy, adam, clipup):
    t = oc.tasks()[task]
    for arm, expected in (("adam_scaled", adam), ("clipup_scaled", clipup)):
        rates = tuple(oc.arm_rates(arm, strategy, t).values())
        np.testing.assert_allclose(rates, expected, rtol=1e-3)
    assert oc.arm_rates("adam", strategy, t) == oc.arm_rates("plain", strategy, t)


def _rows(shifts: dict, maximize: bool = True) -> list[dict]:
    """Two cells; every arm's 20 runs are N(0, 1) draws plus its shift in that cell."""
    rng = np.random.default_rng(0)
    rows = []
    for c, strategy in enumerate(oc.STRATEGIES):
        for a, arm in enumerate(oc.ARMS):
            values = rng.normal(size=20) + shifts.get((strategy, arm), 0.0)
            rows.append(dict(task="t", strategy=strategy, arm=arm,
                             **oc.arm_stats(values, maximize, [0, c, a])))
    return rows


def test_one_clear_win_keeps_the_option():
    result = oc.verdict(_rows({("SysMPGPE", "adam"): 5.0}))
    assert result == dict(decision="stays", wins=["t/SysMPGPE/adam"])


def test_no_win_recommends_removal():
    assert oc.verdict(_rows({}))["decision"] == "remove"
    losses = _rows({("PGPE", "clipup"): -5.0, ("PGPE", "adam"): 0.1})  # a loss, a near tie
    assert oc.verdict(losses) == dict(decision="remove", wins=[])
    outcomes = {r["arm"]: r["outcome"] for r in oc.judge(losses) if r["strategy"] == "PGPE"}
    assert outcomes == dict(plain="-", adam="tie", adam_scaled="tie", clipup="lose",
                            clipup_scaled="tie")


def test_minimising_wins_are_lower_values():
    assert oc.verdict(_rows({("PGPE", "adam"): -5.0}, maximize=False))["wins"] == ["t/PGPE/adam"]
    assert oc.verdict(_rows({("PGPE", "adam"): 5.0}, maximize=False))["decision"] == "remove"


def test_identical_runs_tie_and_nonfinite_is_worst():
    same = oc.arm_stats(np.full(20, 8070.66), True, 0)
    assert oc.compare(same, same) == "tie"
    broken = oc.arm_stats(np.full(20, np.nan), True, 1)
    assert oc.compare(broken, same) == "lose" and oc.compare(same, broken) == "win"


def test_quick_mode_writes_its_files(tmp_path, monkeypatch):
    monkeypatch.setattr(oc, "STRATEGIES", ("PGPE",))
    monkeypatch.setattr(oc, "ARMS", ("plain", "adam"))
    result = oc.main(["--quick", "--tasks", "ellipsoid", "--out", str(tmp_path)])
    names = {p.name for p in tmp_path.iterdir()}
    assert {"cells.csv", "summary.json", "final_best.png", "manifest.json"} <= names
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["verdict"] == result and len(summary["rows"]) == 2
    assert len(summary["final_best"]["ellipsoid/PGPE"]["adam"]) == 3
