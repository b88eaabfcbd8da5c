"""Every command-line module of experiments/ answers ``python -m <module> --help``.

Modules are discovered by walking experiments/: a module with a ``main`` function and an
``if __name__ == "__main__":`` block is a command (``experiments/lib/`` and the private
``_*.py`` helpers are not). Commands built on the shared parser
(``experiments.lib.cli.make_parser``/``figure_parser``, directly or through
``experiments.figures._rastrigin_es``) must list --quick, --seed and --out. The --help
calls (and two bad command lines) run as ``python -m`` runs them (``runpy`` as ``__main__``,
``sys.argv`` set) in one fresh interpreter started from the repository root, the working
directory every command assumes: JAX is imported once, not once per command.
"""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

EXPERIMENTS = REPO / "experiments"

# one worker: the commands' outputs come from one interpreter
pytestmark = pytest.mark.xdist_group("cli")


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(REPO).with_suffix("").parts)


def _is_command(path: Path) -> bool:
    text = path.read_text()
    return bool(re.search(r"^def main\(", text, re.M)) and "__main__" in text


COMMANDS = sorted(_module_name(p) for p in EXPERIMENTS.rglob("*.py")
                  if "lib" not in p.relative_to(EXPERIMENTS).parts
                  and not p.name.startswith("_") and _is_command(p))


def _uses_shared_parser(module: str) -> bool:
    text = (REPO / Path(*module.split("."))).with_suffix(".py").read_text()
    return bool(re.search(r"cli\.(make_parser|figure_parser)\(|_rastrigin_es\.run\(", text))


#: run in a fresh interpreter: each (module, argv) as ``python -m module *argv`` would, its
#: exit code, stdout and stderr as JSON
RUN_AS_MAIN = """
import contextlib, io, json, runpy, sys, traceback, warnings
warnings.filterwarnings("ignore", "'.*' found in sys.modules", RuntimeWarning)
out = []
for module, argv in json.loads(sys.argv[1]):
    stdout, stderr, code = io.StringIO(), io.StringIO(), 0
    sys.argv = [module, *argv]
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            runpy.run_module(module, run_name="__main__", alter_sys=True)
        except SystemExit as exit:
            code = exit.code if isinstance(exit.code, int) else (exit.code is not None)
        except BaseException:
            traceback.print_exc()
            code = 1
    out.append([code, stdout.getvalue(), stderr.getvalue()])
print("RESULT " + json.dumps(out))
"""

#: bad command lines, each with its expected exit code 2 and message
BAD = {
    ("experiments.sweep", ("--no-such-option",)):
        "unrecognized arguments: --no-such-option",
    ("experiments.figures.fig2_rastrigin_max", ("--algorithms", "SyS-MPGPE,CMA")):
        "argument --algorithms: unknown algorithm 'CMA'; choose from SysMPGPE, PGPE, MPGPE",
}


@pytest.fixture(scope="module")
def runs_as_main():
    """(exit code, stdout, stderr) of every command's ``--help`` and of the BAD lines."""
    cases = [(m, ("--help",)) for m in COMMANDS] + list(BAD)
    proc = subprocess.run([sys.executable, "-c", RUN_AS_MAIN, json.dumps(cases)], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return dict(zip(cases, map(tuple, json.loads(line[len("RESULT "):]))))


@pytest.fixture(scope="module")
def helps(runs_as_main):
    """``--help`` output of every command."""
    return {m: runs_as_main[m, ("--help",)] for m in COMMANDS}


def test_commands_found():
    assert {"experiments.reproduce", "experiments.sweep", "experiments.multihost",
            "experiments.figures.fig2_rastrigin_max", "experiments.figures.fig8_pendulum_slice",
            "experiments.studies.pendulum_swingup"} <= set(COMMANDS)
    assert not [m for m in COMMANDS if ".lib" in m or "._" in m]
    figures = [m for m in COMMANDS if m.startswith("experiments.figures.")]
    assert len(figures) == 7 and all(_uses_shared_parser(m) for m in figures)


@pytest.mark.parametrize("module", COMMANDS)
def test_help(helps, module):
    code, stdout, stderr = helps[module]
    assert code == 0, f"python -m {module} --help exited {code}:\n{stderr[-3000:]}"
    assert stdout.lstrip().startswith("usage:"), stdout[:500]
    assert "Traceback" not in stderr
    assert "-h, --help" in stdout
    if _uses_shared_parser(module):
        for option in ("--quick", "--seed", "--out"):
            assert option in stdout, f"{module} --help does not mention {option}"


def test_reproduce_help_lists_its_options(helps):
    code, stdout, _ = helps["experiments.reproduce"]
    assert code == 0
    for option in ("--quick", "--only", "--skip", "--seed", "--runs", "--evaluations",
                   "--out-root", "--no-progress", "--summary", "--claims"):
        assert option in stdout, option


def test_sweep_help_lists_grid_options(helps):
    code, stdout, _ = helps["experiments.sweep"]
    assert code == 0
    for option in ("--algorithms", "--lr-mu", "--lr-sigma", "--lr-pi", "--dims", "--seeds",
                   "--runs", "--evaluations", "--task", "--config", "--resume", "--seed",
                   "--out", "--quick"):
        assert option in stdout, option


@pytest.mark.parametrize("case", list(BAD), ids=["unknown_option", "bad_algorithm_name"])
def test_bad_command_lines_name_a_clear_error(runs_as_main, case):
    code, _, stderr = runs_as_main[case]
    assert code == 2 and BAD[case] in stderr, (code, stderr[-2000:])
    assert "Traceback" not in stderr


def test_analyse_creates_no_default_out_folder(tmp_path, monkeypatch):
    """``--analyse DIR`` reports into DIR: the default --out folder is not created for it,
    while a run without --analyse creates its --out."""
    from pathlib import Path

    from experiments.lib import cli, records

    monkeypatch.setattr(records, "RESULTS_ROOT", tmp_path / "results")
    parser = cli.make_parser("probe", "doc", module="probe", runs=1, evaluations=10)
    parser.add_argument("--analyse", type=Path, default=None)
    args = cli.parse_args(parser, ["--analyse", str(tmp_path)])
    assert not args.out.exists()
    args = cli.parse_args(parser, [])
    assert args.out == tmp_path / "results" / "probe" and args.out.is_dir()
