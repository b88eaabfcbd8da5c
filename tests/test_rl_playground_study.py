"""experiments.studies.rl_playground without Playground: its statistics (Mann-Whitney, Holm,
the pre-registered criterion) on made-up rows, and its whole --quick path with the
project's analytic pendulum standing in for the Playground environments."""
import json

import numpy as np
import pytest

from experiments.studies import rl_playground as study


def _row(env, policy, algorithm, values):
    return {"env": env, "policy": policy, "algorithm": algorithm,
            "final_center_return": list(values)}


def test_holm_adjusts_in_order_and_caps_at_one():
    np.testing.assert_allclose(study.holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    assert study.holm([0.2, 0.9]) == [0.4, 0.9]
    assert study.holm([0.5, 0.9]) == [1.0, 1.0]
    assert study.holm([0.6]) == [0.6]


def test_all_tied_returns_are_undecided():
    assert study.mann_whitney([0.0] * 10, [0.0] * 10) == (50.0, 1.0)


def test_verdicts_follow_the_side_of_u_and_the_criterion_needs_three_sparse_wins():
    high, low = np.arange(10) + 100.0, np.arange(10) * 1.0
    rows = []
    for env in study.ENVS:
        for policy in study.POLICIES:
            sys_values = low if (env, policy) == ("CartpoleSwingup", "mlp") else high
            rows += [_row(env, policy, "SysMPGPE", sys_values),
                     _row(env, policy, "PGPE", low if sys_values is high else high)]
    comparisons = study.compare(rows)
    verdicts = {(c["env"], c["policy"]): c["verdict"] for c in comparisons}
    assert verdicts[("CartpoleSwingup", "mlp")] == "PGPE higher"
    assert sum(v == "SyS-MPGPE higher" for v in verdicts.values()) == 5
    assert all(c["p_holm"] < study.ALPHA for c in comparisons)
    assert study.criterion(comparisons)["holds"]
    # one sparse loss breaks it, whatever the wins
    rows[1]["final_center_return"], rows[0]["final_center_return"] = list(high), list(low)
    verdict = study.criterion(study.compare(rows))
    assert verdict["pgpe_higher"] == 1 and not verdict["holds"]


def test_lr_option_parses_one_value_or_one_per_algorithm():
    assert study.lr_option("0.2") == {"SysMPGPE": 0.2, "PGPE": 0.2}
    assert study.lr_option("SysMPGPE=0.4,PGPE=0.1") == {"SysMPGPE": 0.4, "PGPE": 0.1}
    with pytest.raises(Exception, match="no step size"):
        study.lr_option("SysMPGPE=0.4")


def test_quick_run_writes_its_files(tmp_path, monkeypatch):
    from jpgpe import rl
    from jpgpe.tasks.pendulum import PendulumEnv

    monkeypatch.setattr(rl, "from_playground",
                        lambda name: PendulumEnv(simulator="analytic", damping=0.1))
    out = study.main(["--quick", "--no-progress", "--out", str(tmp_path),
                      "--algorithms", "SysMPGPE,PGPE"])
    assert [r["algorithm"] for r in out["rows"]] == ["SysMPGPE", "PGPE"]
    assert len(out["comparisons"]) == 1 and out["criterion"]["sparse_cells"] == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["settings"]["lr"] == {"SysMPGPE": 0.4, "PGPE": 0.4}
    assert len(summary["rows"][0]["final_center_return"]) == 2
    curves = np.load(tmp_path / "curves.npz")
    assert curves["PendulumSwingup/linear/PGPE/center_reward"].shape == (2, 2)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert {f["name"] for f in manifest["files"]} == {"curves.npz", "rl_playground.png",
                                                       "summary.json"}


def test_evosax_pgpe_runs_beside_them_when_importable(tmp_path, monkeypatch):
    pytest.importorskip("evosax.algorithms")
    from jpgpe import rl
    from jpgpe.tasks.pendulum import PendulumEnv

    monkeypatch.setattr(rl, "from_playground",
                        lambda name: PendulumEnv(simulator="analytic", damping=0.1))
    out = study.main(["--quick", "--no-progress", "--out", str(tmp_path)])
    rows = {r["algorithm"]: r for r in out["rows"]}
    assert set(rows) == {"SysMPGPE", "PGPE", study.EVOSAX}
    assert rows[study.EVOSAX]["strategy"].startswith("evosax.PGPE(population_size=4")
    assert len(rows[study.EVOSAX]["final_center_return"]) == 2
