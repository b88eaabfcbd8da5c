"""The README's "Policy search" snippet runs as written, with a short episode and a small
budget (skipped without MuJoCo Playground, the ``rl`` extra)."""
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

pytestmark = [
    pytest.mark.slow,  # one Playground optimize call: ~30 s on 2 CPU cores
    # skipped without it, found without importing it (collecting costs no Playground import)
    pytest.mark.skipif(importlib.util.find_spec("mujoco_playground") is None,
                       reason="needs MuJoCo Playground (the rl extra)"),
]

README = Path(__file__).resolve().parent.parent / "README.md"
# what the snippet says -> what the test runs (same code, CPU-test sizes)
SMALLER = {"episode_length=1000": "episode_length=20", "num_evaluations=3200": "num_evaluations=16",
           "num_runs=10": "num_runs=2", "num_episodes=20": "num_episodes=2"}


def _snippet() -> str:
    section = README.read_text().split("## Policy search", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Policy search section should have one python block"
    return blocks[0]


def test_readme_policy_search_snippet_runs(capsys):
    code = _snippet()
    for big, small in SMALLER.items():
        assert big in code, f"the README snippet no longer contains {big!r}"
        code = code.replace(big, small)
    namespace = {}
    exec(compile(code, str(README), "exec"), namespace)  # noqa: S102 - our own README
    task, result = namespace["task"], namespace["result"]
    assert result.center_params.shape == (2, task.num_params) == (2, 4)
    params = namespace["policy_params"]
    assert params["kernel"].shape == (3, 1) and params["bias"].shape == (1,)
    printed = np.array(capsys.readouterr().out.strip().strip("[]").split(), float)
    assert printed.shape == (2,)  # one return per run
    assert np.all(np.isfinite(printed)) and np.all((0 <= printed) & (printed <= 20))
