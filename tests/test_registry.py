"""A strategy is two files: the module of docs/ARCHITECTURE.md, dropped into a copy of the
package, is jpgpe.<Name>, has a name in jpgpe.presets and passes the shared contract tests."""
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def example_module() -> str:
    doc = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    section = doc[doc.index("## Adding a strategy"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.fixture(scope="module")
def copy_with_local_search(tmp_path_factory):
    root = tmp_path_factory.mktemp("copy")
    shutil.copytree(ROOT / "jpgpe", root / "jpgpe", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tests", root / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    (root / "jpgpe" / "strategies" / "local_search.py").write_text(example_module())
    return root


def run(root, *args):
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, *args], cwd=root, env=env, capture_output=True,
                          text=True, timeout=600)


def test_the_new_module_is_exported_named_and_registered(copy_with_local_search):
    code = ("import jpgpe; s = jpgpe.LocalSearch(3); "
            "assert jpgpe.STRATEGIES['LocalSearch'] is type(s); "
            "assert jpgpe.presets.algorithm_name('local_search') == 'LocalSearch'; "
            "assert jpgpe.presets.label('LocalSearch') == 'local search'; print(jpgpe.__file__)")
    out = run(copy_with_local_search, "-c", code)
    assert out.returncode == 0, out.stderr
    assert str(copy_with_local_search) in out.stdout  # the copy ran, not the installed tree


def test_the_contract_tests_pick_it_up(copy_with_local_search):
    out = run(copy_with_local_search, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider",
              "tests/test_strategies.py", "-k",
              "LocalSearch and (shapes or seed or vmap_over or all_nonfinite)")
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    passed = int(re.search(r"(\d+) passed", out.stdout).group(1))
    assert passed == 4, out.stdout[-2000:]
