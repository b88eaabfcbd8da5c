"""Every command-line script in experiments/ answers --help (exit 0, the shared options listed).

Scripts are discovered by glob: an ``experiments/*.py`` file with a ``main`` function, an
``if __name__ == "__main__":`` block and an argparse parser (its own, ``common.make_parser``
or another experiments module's); helper modules (``common.py``, ``__init__.py``,
``fig3_evosax_compare.py``) and scripts that read ``sys.argv`` by hand are skipped. Scripts built on
``experiments.common.make_parser`` must list --quick, --seed and --out. The --help calls
run in parallel subprocesses, both as ``python experiments/X.py`` and ``python -m
experiments.X``, from a directory other than the repository (so no path is assumed).
"""
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
EXPERIMENTS = REPO / "experiments"


def _is_script(path: Path) -> bool:
    text = path.read_text()
    return bool(re.search(r"^def main\(", text, re.M)) and "__main__" in text


def _uses_argparse(path: Path, seen=None) -> bool:
    """argparse directly, through common.make_parser, or through another experiments module."""
    text = path.read_text()
    if "argparse" in text or "make_parser(" in text:
        return True
    seen = set() if seen is None else seen
    for mod in re.findall(r"^from experiments\.(\w+) import", text, re.M):
        dep = EXPERIMENTS / f"{mod}.py"
        if mod not in seen and mod != "common" and dep.exists():
            seen.add(mod)
            if _uses_argparse(dep, seen):
                return True
    return False


SCRIPTS = sorted(p for p in EXPERIMENTS.glob("*.py") if _is_script(p) and _uses_argparse(p))
# scripts with a main but no argument parser (positional sys.argv): no --help to test
NO_PARSER = sorted(p.stem for p in EXPERIMENTS.glob("*.py")
                   if _is_script(p) and not _uses_argparse(p))


def _uses_common_parser(path: Path, seen=None) -> bool:
    """Whether the script's parser comes from common.make_parser (directly or via a module)."""
    text = path.read_text()
    if "make_parser(" in text:
        return True
    seen = seen or set()
    for mod in re.findall(r"^from experiments\.(\w+) import", text, re.M):
        dep = EXPERIMENTS / f"{mod}.py"
        if dep.exists() and mod not in seen and mod != "common":
            seen.add(mod)
            if _uses_common_parser(dep, seen):
                return True
    return False


@pytest.fixture(scope="module")
def helps(tmp_path_factory):
    """``--help`` output of every script, run both ways, all subprocesses at once."""
    cwd = tmp_path_factory.mktemp("cwd")
    env_path = {"PYTHONPATH": str(REPO)}
    import os

    env = {**os.environ, **env_path}
    procs = {}
    for path in SCRIPTS:
        procs[(path.stem, "path")] = subprocess.Popen(
            [sys.executable, str(path), "--help"], cwd=cwd, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        procs[(path.stem, "module")] = subprocess.Popen(
            [sys.executable, "-m", f"experiments.{path.stem}", "--help"], cwd=cwd, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {}
    for key, p in procs.items():
        stdout, stderr = p.communicate(timeout=300)
        out[key] = (p.returncode, stdout, stderr)
    return out


def test_scripts_found():
    names = {p.stem for p in SCRIPTS}
    assert {"reproduce", "sweep", "fig2_rastrigin_max"} <= names
    assert not names & {"common", "__init__", "fig3_evosax_compare"}
    if NO_PARSER:
        import warnings
        warnings.warn(f"experiments scripts without --help (no argparse): {', '.join(NO_PARSER)}")


@pytest.mark.parametrize("how", ["path", "module"])
@pytest.mark.parametrize("script", [p.stem for p in SCRIPTS])
def test_help(helps, script, how):
    code, stdout, stderr = helps[(script, how)]
    assert code == 0, f"{script} --help ({how}) exited {code}:\n{stderr[-3000:]}"
    assert stdout.lstrip().startswith("usage:"), stdout[:500]
    assert "Traceback" not in stderr
    assert "-h, --help" in stdout
    if _uses_common_parser(EXPERIMENTS / f"{script}.py"):
        for option in ("--quick", "--seed", "--out"):
            assert option in stdout, f"{script} --help does not mention {option}"


def test_reproduce_help_lists_figures(helps):
    code, stdout, _ = helps[("reproduce", "module")]
    assert code == 0
    for option in ("--quick", "--only", "--seed", "--out-root"):
        assert option in stdout


def test_sweep_help_lists_grid_options(helps):
    code, stdout, _ = helps[("sweep", "path")]
    assert code == 0
    for option in ("--algorithms", "--lr-mu", "--lr-sigma", "--lr-pi", "--dims", "--seeds",
                   "--runs", "--evaluations", "--task", "--config", "--resume", "--seed",
                   "--out", "--quick"):
        assert option in stdout, option


def test_unknown_option_is_an_error():
    r = subprocess.run([sys.executable, str(EXPERIMENTS / "sweep.py"), "--no-such-option"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "unrecognized arguments: --no-such-option" in r.stderr
