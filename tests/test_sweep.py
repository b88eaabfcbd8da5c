"""experiments.sweep: a tiny sweep end to end, SIGKILL + --resume, bad checkpoints, bad input.

The kill test runs the sweep in a subprocess, waits until the second group has written a
checkpoint (so the first group is finished and the second is mid-run), SIGKILLs it, resumes
it with --resume and checks that every result array equals (exactly) that of an
uninterrupted sweep with the same seed. Only the killed sweep needs a process of its own: the
uninterrupted sweep, the resumes and the refused resumes run ``sweep.main`` here (the resume
reuses the uninterrupted sweep's compiled programs).
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments import sweep
from experiments.lib import runs

REPO = Path(__file__).resolve().parent.parent
COMMAND = [sys.executable, "-m", "experiments.sweep"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

TINY = ["--algorithms", "SysMPGPE,PGPE", "--lr-mu", "0.05,0.2", "--dims", "4",
        "--seeds", "0,1", "--runs", "2", "--evaluations", "400", "--log-points", "8",
        "--seed", "3", "--no-progress"]
# long enough that a kill lands mid-group (tens of chunks, one checkpoint per chunk)
KILL = ["--algorithms", "SysMPGPE,PGPE", "--lr-mu", "0.05,0.2", "--dims", "10",
        "--seeds", "0,1", "--runs", "2", "--evaluations", "40000", "--log-points", "40",
        "--checkpoint-every", "1", "--seed", "7", "--no-progress"]


def _arrays(out: Path) -> dict:
    """Every number the sweep produced: group npz arrays, per-setting npz, summary.csv."""
    got = {}
    for folder in ("groups", "settings"):
        for f in sorted((out / folder).glob("*.npz")):
            with np.load(f) as z:
                for k in z.files:
                    got[f"{folder}/{f.stem}/{k}"] = z[k]
    got["summary.csv"] = (out / "summary.csv").read_text()
    return got


def _assert_same(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for k in a:
        if isinstance(a[k], str):
            assert a[k] == b[k], k
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_tiny_sweep_end_to_end(tmp_path, capsys):
    out = tmp_path / "sweep"
    res = sweep.main([*TINY, "--out", str(out)])
    # 2 algorithms x 1 dimension = 2 groups of 2 settings (tied learning rates) each
    assert len(res["rows"]) == 4
    printed = capsys.readouterr().out
    assert "best_quality_mean" in printed and "SysMPGPE" in printed and "PGPE" in printed

    spec = json.loads((out / "sweep_config.json").read_text())
    assert spec["lr_mu"] == [0.05, 0.2] and spec["lr_sigma"] is None and spec["dims"] == [4]
    for g in ("sysmpgpe_d4", "pgpe_d4"):
        with np.load(out / "groups" / f"{g}.npz") as z:
            d = {k: z[k] for k in z.files}
        R = 2 * 2 * 2  # settings x seeds x runs, one vmapped call
        L = d["evaluations"].shape[0]
        assert L == 8 and d["evaluations"][-1] <= 400
        for k in ("best_so_far", "center_reward", "mean_reward"):
            assert d[k].shape == (R, L) and np.all(np.isfinite(d[k]))
        # maximising: the best sample so far is at least every mean of samples so far
        assert np.all(d["best_so_far"] >= np.maximum.accumulate(d["mean_reward"], axis=1) - 1e-4)
        # run axis (setting, seed, run): per-run hyperparameters and seed labels
        np.testing.assert_allclose(d["hp_lr_mu"], np.repeat([0.05, 0.2], 4))
        np.testing.assert_allclose(d["hp_lr_sigma"], np.repeat([0.05, 0.2], 4))  # tied
        if g.startswith("sysmpgpe"):
            np.testing.assert_allclose(d["hp_lr_pi"], np.repeat([0.025, 0.1], 4))
        np.testing.assert_array_equal(d["seed"], np.tile([0, 0, 1, 1], 2))
        np.testing.assert_array_equal(d["setting"], np.repeat([0, 1], 4))
        # every run had its own key: no two runs share a trajectory
        assert len({tuple(r) for r in d["best_so_far"]}) == R
        info = json.loads((out / "groups" / f"{g}.json").read_text())
        assert info["num_runs"] == R and info["spec"]["dims"] == int(g.split("_d")[1])
        assert not (out / "checkpoints" / f"{g}.ckpt.npz").exists()  # removed when done

    rows = (out / "summary.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == list(sweep.CSV_COLUMNS)
    assert len(rows) == 5
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["rows"]) == 4 and set(summary["best_per_group"]) == {
        "SysMPGPE n=4", "PGPE n=4"}
    for r in summary["rows"]:
        assert 0.0 <= r["best_quality_mean"] <= 1.0 and r["runs"] == 4
        assert (r["lr_pi"] is None) == (r["algorithm"] == "PGPE")
        # the per-setting files hold exactly that setting's runs
        run = runs.load_run(out / "settings", r["setting"])
        assert run["curves"]["best_so_far"].shape == (4, 8)
        assert run["summary"]["lr_mu"] == r["lr_mu"]
        best = run["curves"]["best_so_far"][:, -1].astype(float)
        np.testing.assert_allclose(r["final_best_value_mean"], best.mean(), rtol=1e-5)
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == PNG_MAGIC and len(png) > 1000

    # the same sweep again: refused without --resume, skipped entirely with it
    with pytest.raises(SystemExit) as exc:
        sweep.main([*TINY, "--out", str(out)])
    assert exc.value.code == 2
    assert "--resume" in capsys.readouterr().err
    before = _arrays(out)
    sweep.main([*TINY, "--out", str(out), "--resume"])
    _assert_same(before, _arrays(out))
    # its sweep_config.json is a valid --config describing the same sweep
    _, again = sweep.resolve(["--config", str(out / "sweep_config.json"),
                              "--out", str(tmp_path / "again")])
    assert again == spec


def test_config_file_and_overrides(tmp_path):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"algorithms": "PGPE", "lr-mu": [0.1], "lr_sigma": "0.05,0.2",
                               "dims": [3], "seeds": [5], "runs": 3, "evaluations": 200,
                               "log_points": 4, "task": "rastrigin-min", "seed": 11}))
    _, spec = sweep.resolve(["--config", str(cfg), "--out", str(tmp_path / "o"),
                             "--runs", "2"])
    assert spec["algorithms"] == ["PGPE"] and spec["lr_sigma"] == [0.05, 0.2]
    assert spec["runs"] == 2  # command line beats the file
    assert spec["seed"] == 11 and spec["task"] == "rastrigin-min" and spec["seeds"] == [5]
    res = sweep.main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--no-progress"])
    assert [r["lr_sigma"] for r in res["rows"]] == [0.05, 0.2]
    for r in res["rows"]:  # minimising: quality in [0, 1], runs = seeds x runs
        assert r["runs"] == 3 and 0 <= r["best_quality_mean"] <= 1
    # explicit --lr-pi: a full product of the lists for the mixtures
    _, spec = sweep.resolve(["--lr-mu", "0.1,0.2", "--lr-pi", "0.01,0.02,0.03", "--out",
                             str(tmp_path / "p")])
    assert len(sweep.settings_of(spec, "SysMPGPE")) == 6
    assert len(sweep.settings_of(spec, "PGPE")) == 2  # no alpha_pi for PGPE


def test_kill_and_resume_equals_uninterrupted(tmp_path, capsys):
    ref, out = tmp_path / "ref", tmp_path / "killed"
    sweep.main([*KILL, "--out", str(ref)])
    reference = _arrays(ref)

    proc = subprocess.Popen([*COMMAND, *KILL, "--out", str(out)],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ckpt = out / "checkpoints" / "pgpe_d10.ckpt.npz"  # the second group, mid-run
    deadline = time.time() + 240
    try:
        while not ckpt.exists():
            assert proc.poll() is None, "sweep ended before a checkpoint appeared: " + \
                proc.stderr.read().decode()
            assert time.time() < deadline, "no checkpoint within 240 s"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert ckpt.exists() and (out / "groups" / "sysmpgpe_d10.npz").exists()
    assert not (out / "groups" / "pgpe_d10.json").exists(), "the kill came too late"

    # two copies of the interrupted sweep for the error cases below
    corrupt, other = tmp_path / "corrupt", tmp_path / "other"
    shutil.copytree(out, corrupt)
    shutil.copytree(out, other)

    sweep.main([*KILL, "--resume", "--out", str(out)])
    info = json.loads((out / "groups" / "pgpe_d10.json").read_text())
    assert info["resumed"] is True
    _assert_same(reference, _arrays(out))

    # a corrupt checkpoint: a clear error (the command's exit, not a traceback), no silent
    # restart
    capsys.readouterr()
    (corrupt / "checkpoints" / "pgpe_d10.ckpt.npz").write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit) as exc:
        sweep.main([*KILL, "--resume", "--out", str(corrupt)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "checkpoint" in err and "corrupt" in err
    assert not (corrupt / "groups" / "pgpe_d10.json").exists()

    # a checkpoint of other settings (another --lr-mu for the unfinished PGPE group only:
    # pass the finished group's settings unchanged by dropping it from the sweep)
    args = [a if a != "SysMPGPE,PGPE" else "PGPE" for a in KILL]
    args[args.index("--lr-mu") + 1] = "0.05,0.3"
    with pytest.raises(SystemExit) as exc:
        sweep.main([*args, "--resume", "--out", str(other)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "checkpoint" in err and "lr_mu" in err
    assert not (other / "groups" / "pgpe_d10.json").exists()


def test_finished_group_with_other_settings_is_an_error(tmp_path, capsys):
    out = tmp_path / "s"
    small = ["--algorithms", "PGPE", "--dims", "3", "--runs", "1", "--evaluations", "40",
             "--log-points", "2", "--no-progress", "--out", str(out)]
    sweep.main(small)
    with pytest.raises(SystemExit) as exc:
        sweep.main([*small, "--resume", "--lr-mu", "0.3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "pgpe_d3" in err and "other settings" in err and "0.3" in err
    # --overwrite starts afresh
    res = sweep.main([*small, "--overwrite", "--lr-mu", "0.3"])
    assert res["rows"][0]["lr_mu"] == 0.3


@pytest.mark.parametrize("args, message", [
    (["--algorithms", "ES"], "--algorithms: unknown 'ES'"),
    (["--algorithms", "CMA"], "choose from SysMPGPE, PGPE, MPGPE"),
    (["--lr-mu", "0.1,-2"], "--lr-mu: '-2' is out of range"),
    (["--lr-mu", "abc"], "--lr-mu: 'abc' is not a number"),
    (["--lr-sigma", "0.1,0.1"], "given twice"),
    (["--lr-pi", "inf"], "--lr-pi: 'inf' is out of range"),
    (["--dims", "0"], "--dims: '0' must be an integer >= 1"),
    (["--seeds", "1.5"], "--seeds: '1.5' must be an integer"),
    (["--task", "sphere"], "--task: unknown 'sphere'"),
    (["--evaluations", "1"], "less than one update"),
    (["--resume", "--overwrite"], "contradict"),
    (["--config", "/nonexistent/sweep.json"], "no such file"),
])
def test_bad_input_gives_clear_errors(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        sweep.main([*args, "--out", str(tmp_path / "o"), "--no-progress"])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_bad_config_files(tmp_path, capsys):
    for text, message in (("{not json", "not a readable JSON"), ("[1, 2]", "JSON object"),
                          ('{"lr_mu": [0.1], "learning_rate": 1}', "unknown key 'learning_rate'"),
                          ('{"runs": "many"}', "--runs: 'many' is not an integer")):
        cfg = tmp_path / "c.json"
        cfg.write_text(text)
        with pytest.raises(SystemExit):
            sweep.main(["--config", str(cfg), "--out", str(tmp_path / "o")])
        assert message in capsys.readouterr().err
