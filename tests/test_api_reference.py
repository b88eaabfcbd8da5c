"""The generated API reference (``python -m tools.api_reference``) builds without a warning,
a warning fails it, and every ``python`` block of docs/API.md runs as written."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
API_MD = ROOT / "docs" / "API.md"
PAGES = ("jpgpe", "jpgpe/strategies/symmetric", "jpgpe/transforms", "jpgpe/loop")


def _build(out: Path, *args: str, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    """The tool in a fresh process (it adjusts imported modules for pdoc)."""
    pytest.importorskip("pdoc")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(pythonpath or ""), str(ROOT),
                                                    env.get("PYTHONPATH", "")) if p)
    return subprocess.run([sys.executable, "-m", "tools.api_reference", "--out", str(out), *args],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # imports and renders every module: ~10-25 s on 2 CPU cores
def test_reference_of_jpgpe_builds_without_warnings(tmp_path):
    done = _build(tmp_path)
    assert done.returncode == 0, done.stderr
    for page in PAGES:
        assert (tmp_path / f"{page}.html").is_file(), page
    assert "jpgpe.html" in (tmp_path / "index.html").read_text()  # the index opens the package
    index = (tmp_path / "jpgpe.html").read_text()
    for name in ("SysMPGPE", "optimize", "register"):
        assert f'id="{name}"' in index, name
    assert 'href="jpgpe/strategies/symmetric.html"' not in index  # listed by jpgpe.strategies
    assert 'href="strategies/symmetric.html"' in (tmp_path / "jpgpe/strategies.html").read_text()


def _package(root: Path, docstring: str) -> Path:
    (root / "tinypkg").mkdir()
    (root / "tinypkg" / "__init__.py").write_text(
        f'"""A tiny package."""\n\n\ndef f(x):\n    """{docstring}"""\n    return x\n')
    return root


def test_a_clean_package_passes(tmp_path):
    done = _build(tmp_path / "api", "--package", "tinypkg",
                  pythonpath=_package(tmp_path, "The identity: :func:`f` returns ``x``."))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "api" / "tinypkg.html").is_file()


def test_a_warning_fails_the_build(tmp_path):
    done = _build(tmp_path / "api", "--package", "tinypkg",
                  pythonpath=_package(tmp_path, "The identity.\n\n    .. include:: nowhere.md\n"))
    assert done.returncode == 1
    assert "Cannot include" in done.stderr and "not clean" in done.stderr


def _examples() -> list[str]:
    return re.findall(r"```python\n(.*?)```", API_MD.read_text(), flags=re.S)


def test_api_md_has_examples_and_no_session_talk():
    text = API_MD.read_text()
    assert len(_examples()) >= 6 and len(text.splitlines()) < 185
    assert "CHANGELOG.md" in text and "python -m tools.api_reference" in text
    assert not re.search(r"\bsession\b|\bissue \d", text, flags=re.I)


@pytest.mark.slow  # a few small optimize calls: ~20 s on 2 CPU cores
def test_api_md_examples_run():
    namespace = {}
    for i, block in enumerate(_examples()):
        exec(compile(block, f"{API_MD}:block{i}", "exec"), namespace)  # noqa: S102 - our docs
