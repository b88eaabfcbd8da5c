"""The Rastrigin figure scripts (Figs. 2-6) and reproduce.py: --quick runs into a tmp dir.

Each script runs in-process with tiny sizes; the test reads back what it wrote and checks
shapes, finite values and run counts, and that the PNGs are PNGs. One small statistical
check: SyS-MPGPE ahead of PGPE when maximising a 20-D Rastrigin.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments import common

REPO = Path(__file__).resolve().parent.parent
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

try:
    import evosax  # noqa: F401
    HAVE_EVOSAX = True
except ImportError:
    HAVE_EVOSAX = False


def _check_png(path: Path):
    assert path.exists(), path
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000 and data[12:16] == b"IHDR"


def _check_run(out: Path, name: str, runs: int, *, max_points: int = 300):
    got = common.load_run(out, name)
    c, s = got["curves"], got["summary"]
    L = c["evaluations"].shape[0]
    assert 2 <= L <= max_points
    assert np.all(np.diff(c["evaluations"]) > 0)
    for key in ("best_so_far", "center_reward", "mean_reward"):
        assert c[key].shape == (runs, L), (name, key, c[key].shape)
        assert np.all(np.isfinite(c[key]))
    assert c["best_reward"].shape == (runs,)
    assert s["runs"] == runs and s["name"] == name
    assert s["meta"]["versions"]["jax"] and s["meta"]["machine"]["jax_backend"]
    assert s["meta"]["command"].startswith("python -m experiments.")
    csv = np.loadtxt(out / f"{name}.csv", delimiter=",", skiprows=1, ndmin=2)
    assert csv.shape == (L, 13)
    np.testing.assert_allclose(csv[:, 1], c["best_so_far"].mean(0), rtol=1e-4)
    return c, s


def _monotone(curve, maximize=True):
    d = np.diff(curve, axis=-1)
    return np.all(d >= -1e-3) if maximize else np.all(d <= 1e-3)


def test_fig2_quick(tmp_path):
    from experiments import fig2_rastrigin_max as fig2

    out = tmp_path / "fig2"
    res = fig2.main(["--quick", "--no-progress", "--out", str(out), "--runs", "3",
                     "--evaluations", "4000", "--dims", "10"])
    assert [r["algorithm"] for r in res["rows"]] == ["SyS-MPGPE", "PGPE", "MPGPE"]
    for name in fig2.ALGORITHMS:
        c, s = _check_run(out, name, 3)
        assert _monotone(c["best_so_far"])
        assert c["evaluations"][-1] == 4000
        # every value is a 10-D Rastrigin value: between 0 and the maximum
        assert np.all(c["best_so_far"] <= 10 * 40.3533 + 1e-2) and np.all(c["best_so_far"] >= 0)
        assert s["reach_best_so_far"]["runs"] == 3
        assert s["threshold"] == pytest.approx(0.999 * 10 * 40.35329019383896, rel=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["rows"]) == 3 and summary["meta"]["seed"] == 0
    _check_png(out / "fig2.png")


@pytest.mark.parametrize("module,fig,maximize", [("fig3_rastrigin_min", "fig3", False),
                                                  ("fig4_rastrigin_max_es", "fig4", True)])
def test_fig3_fig4_quick(tmp_path, module, fig, maximize):
    import importlib

    mod = importlib.import_module(f"experiments.{module}")
    out = tmp_path / fig
    compare = maximize and HAVE_EVOSAX  # the optional evosax curves, where installed
    res = mod.main(["--quick", "--no-progress", "--out", str(out), "--runs", "3",
                    "--evaluations", "3000", "--dims", "8", "--search-runs", "2",
                    "--es-populations", "6:36,15:100", "--es-recombination", "none"]
                   + (["--compare", "--compare-population", "20"] if compare else []))
    search = json.loads((out / "es_search.json").read_text())
    assert len(search["rows"]) == 2
    chosen = search["chosen"]
    vals = [r["final_best_mean"] for r in search["rows"]]
    assert chosen["final_best_mean"] == (max(vals) if maximize else min(vals))
    assert res["es_choice"].startswith(f"({chosen['mu']},{chosen['lambda']})")
    for name in ("sys_mpgpe", "pgpe", "es"):
        c, s = _check_run(out, name, 3)
        assert _monotone(c["best_so_far"], maximize)
        assert s["maximize"] is maximize
    for mu, lam in ((6, 36), (15, 100)):
        _check_run(out / "es_search", f"es_{mu}_{lam}_none", 2)
    if compare:
        assert [r["algorithm"] for r in res["rows"]][-2:] == ["evosax PGPE", "evosax SNES"]
        for name in ("evosax_pgpe", "evosax_snes"):
            c, _ = _check_run(out, name, 3)
            assert _monotone(c["best_so_far"]) and c["evaluations"][-1] <= 3000
            assert np.all(c["best_so_far"] <= 8 * 40.3533 + 1e-2)
    _check_png(out / f"{fig}.png")


def test_fig5_quick_one_call_grid(tmp_path):
    from experiments import fig5_meta_params as fig5

    out = tmp_path / "fig5"
    res = fig5.main(["--quick", "--no-progress", "--out", str(out), "--runs", "2",
                     "--evaluations", "2000", "--dims", "6", "--lr", "0.05,0.2",
                     "--lr-pi", "0.5,1"])
    assert len(res["rows"]) == 4
    c, s = _check_run(out, "grid", 8)  # 4 settings x 2 runs in one optimize call
    assert s["lr_mu"] == [0.05, 0.05, 0.05, 0.05, 0.2, 0.2, 0.2, 0.2]
    assert s["lr_pi"] == pytest.approx([0.025, 0.025, 0.05, 0.05, 0.1, 0.1, 0.2, 0.2])
    part, ps = _check_run(out, "lr0p2_pi0p1", 2)
    np.testing.assert_allclose(part["best_so_far"], c["best_so_far"][4:6])
    assert ps["lr_mu"] == 0.2 and ps["lr_pi"] == pytest.approx(0.1)
    _check_png(out / "fig5.png")


def test_fig6_quick(tmp_path):
    from experiments import fig6_dimensions as fig6

    out = tmp_path / "fig6"
    res = fig6.main(["--quick", "--no-progress", "--out", str(out)])
    dims = [r["dims"] for r in res["rows"]]
    assert dims == [5, 10, 20]
    for r in res["rows"]:
        c, s = _check_run(out, f"n{r['dims']}", 4, max_points=50)
        assert s["dims"] == r["dims"] and c["evaluations"][-1] <= r["budget"]
        assert s["lr_mu"] == pytest.approx(fig6.meta_params(r["dims"])[0])
    summary = json.loads((out / "summary.json").read_text())
    assert "growth_per_10x_dims" in summary
    _check_png(out / "fig6.png")
    _check_png(out / "fig6_scaling.png")


def test_fig6_meta_params_halve_per_decade():
    from experiments import fig6_dimensions as fig6

    assert fig6.meta_params(20) == pytest.approx((0.025, 0.0125))
    assert fig6.meta_params(200) == pytest.approx((0.0125, 0.00625))
    assert fig6.meta_params(2000) == pytest.approx((0.00625, 0.003125))
    assert fig6.budget(2000, 400_000, 8.0) == 3_200_000
    assert fig6.growth_per_decade([20, 200, 2000], [1e3, 6.5e3, 6.5**2 * 1e3]) == pytest.approx(6.5)


def test_reproduce_runs_selected_figures(tmp_path, capsys):
    from experiments import reproduce

    rc = reproduce.main(["--quick", "--no-progress", "--only", "fig5",
                         "--out-root", str(tmp_path), "--summary", str(tmp_path / "t.json")])
    assert rc == 0
    table = json.loads((tmp_path / "t.json").read_text())["figures"]
    assert [(r["figure"], r["status"]) for r in table] == [("fig5", "ok")]
    assert (tmp_path / "fig5_meta_params" / "fig5.png").exists()
    assert "reproduce: results" in capsys.readouterr().out
    for fig in ("fig2", "fig3", "fig4", "fig5", "fig6"):
        assert reproduce.find_module(fig) is not None


@pytest.mark.parametrize("argv,needle", [
    (["--runs", "0"], "positive integer"),
    (["--evaluations", "abc"], "positive integer"),
    (["--algorithms", "pgpe,cmaes"], "unknown"),
    (["--lr", "-1"], "positive number"),
    (["--quick", "--evaluations", "1"], "less than one update"),
])
def test_cli_validation(argv, needle, capsys, tmp_path):
    from experiments import fig2_rastrigin_max as fig2

    with pytest.raises(SystemExit):
        fig2.main(argv + ["--out", str(tmp_path)])
    assert needle in capsys.readouterr().err


def test_compare_without_evosax_says_how_to_install(capsys, tmp_path):
    if HAVE_EVOSAX:
        pytest.skip("evosax is installed: test_fig3_fig4_quick runs --compare")
    from experiments import fig4_rastrigin_max_es as fig4

    with pytest.raises(SystemExit):
        fig4.main(["--quick", "--compare", "--out", str(tmp_path)])
    assert "pip install jpgpe[compare]" in capsys.readouterr().err


@pytest.mark.parametrize("style", ["script", "module"])
def test_scripts_run_both_ways(style):
    cmd = ([sys.executable, "experiments/fig6_dimensions.py", "--help"] if style == "script"
           else [sys.executable, "-m", "experiments.fig6_dimensions", "--help"])
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "--dims" in out.stdout and "--quick" in out.stdout


def test_sys_mpgpe_ahead_of_pgpe_when_maximising():
    """SyS-MPGPE beats PGPE on a 20-D maximisation by more than the runs' noise."""
    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n, runs, evals, box = 20, 8, 10_000, (-ras.BOUND, ras.BOUND)
    finals = {}
    for i, s in enumerate([jpgpe.SysMPGPE(n, box, lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1),
                           jpgpe.PGPE(n, box, lr_mu=0.2, lr_sigma=0.2)]):
        res = jpgpe.optimize(s, ras.rastrigin, jax.random.PRNGKey(123 + i),
                             num_evaluations=evals, num_runs=runs, num_log_points=10,
                             progress=False)
        finals[i] = np.asarray(res.best_so_far[:, -1]) / ras.rastrigin_max(n)
    gap = finals[0].mean() - finals[1].mean()
    stderr = np.sqrt(finals[0].var(ddof=1) / runs + finals[1].var(ddof=1) / runs)
    assert gap > 3 * stderr, (gap, stderr, finals)
