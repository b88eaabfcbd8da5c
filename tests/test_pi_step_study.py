"""The registered comparison of experiments/studies/pi_step.py, and a tiny run of it."""
import json

import pytest

from experiments.studies import pi_step


def _arm(arm, mean, sd, maximize=True, successes=None, runs=20, reach=None):
    row = {"task": "t", "cell": "c", "arm": arm, "mean": mean, "sd": sd, "runs": runs,
           "maximize": maximize}
    if successes is not None:
        row.update(successes=successes, reach_mean=reach, reach_sd=(reach or 0) * 0.1)
    return row


@pytest.mark.parametrize("paper, rule, worse, better", [
    (_arm("paper", 10, 2), _arm("rule", 11, 1), False, False),      # within the spread
    (_arm("paper", 10, 2), _arm("rule", 7.9, 1), True, False),      # lower by > sd
    (_arm("paper", 10, 2), _arm("rule", 12.1, 1), False, True),
    (_arm("paper", 10, 2, False), _arm("rule", 12.1, 1, False), True, False),  # minimising
    (_arm("paper", 10, 2, successes=15), _arm("rule", 10, 2, successes=5), True, False),
    (_arm("paper", 10, 2, successes=5), _arm("rule", 10, 2, successes=15), False, True),
    (_arm("paper", 10, 2, successes=20, reach=1e5),
     _arm("rule", 10, 2, successes=20, reach=5e4), False, True),   # both always reach: faster
])
def test_verdict(paper, rule, worse, better):
    v = pi_step.verdict(paper, rule)
    assert (v["worse"], v["better"]) == (worse, better)


def test_the_claim_needs_no_worse_and_one_better():
    rows = [_arm("paper", 10, 2), _arm("rule", 12.5, 1),
            dict(_arm("paper", 10, 2), cell="d"), dict(_arm("rule", 10, 1), cell="d")]
    assert pi_step.verdicts(rows)[1]["claim_holds"]
    rows[3]["mean"] = 7.0
    claim = pi_step.verdicts(rows)[1]
    assert not claim["claim_holds"] and claim["worse"] == ["t d"]


def test_a_tiny_run_writes_every_arm(tmp_path):
    out = pi_step.main(["--quick", "--parts", "min", "--no-progress", "--out", str(tmp_path)])
    assert [(r["cell"], r["arm"]) for r in out["arms"]] == [
        ("alpha=0.2", "paper"), ("alpha=0.0125", "paper"),
        ("alpha=0.2", "rule"), ("alpha=0.0125", "rule")]
    assert out["arms"][0]["lr_pi"] == pytest.approx(0.1) and out["arms"][2]["lr_pi"] is None
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["verdicts"]) == 2
    assert (tmp_path / "pi_step.png").stat().st_size and (tmp_path / "arms.csv").exists()
