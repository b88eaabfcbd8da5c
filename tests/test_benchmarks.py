"""The benchmark scripts still run (tiny sizes), and the alternatives they time compute the
same thing."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import microbench  # noqa: E402


def test_accumulation_formulations_agree_with_a_loop():
    c = np.asarray(jax.random.randint(jax.random.key(0), (40, 7), 0, microbench.K))
    g = np.asarray(jax.random.normal(jax.random.key(1), (40, 7)))
    want = np.zeros((microbench.K, 7))
    for p in range(40):
        for i in range(7):
            want[c[p, i], i] += g[p, i]
    for name, fn in microbench.ACCUMULATE.items():
        np.testing.assert_allclose(np.asarray(fn(c, g)), want, rtol=1e-5, atol=1e-5, err_msg=name)


@pytest.mark.parametrize("argv", [
    ["microbench.py", "cos", "--quick", "--updates", "8", "--repeats", "1"],
    ["bench_large_batch.py", "--quick", "--pairs", "10", "--dims", "20", "--repeats", "1"],
])
def test_benchmark_writes_positive_timings(tmp_path, argv):
    out = tmp_path / "out.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / argv[0]), *argv[1:], "--out", str(out)],
                   check=True, cwd=ROOT, capture_output=True, timeout=600)
    data = json.loads(out.read_text())
    rows = data["rows"] if "rows" in data else [r for rs in data["results"].values() for r in rs]
    assert rows and all(r["us_per_update"] > 0 for r in rows)
    assert data["machine"]["backend"] == "cpu"
