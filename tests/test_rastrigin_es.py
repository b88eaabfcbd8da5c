"""Figs. 3/4 run their run sets at once in threads (``--workers``): the search table, the
choice and every saved curve equal those of the run sets run one after another."""
from __future__ import annotations

import json

import numpy as np

from experiments.figures import fig3_rastrigin_min as fig3

ARGV = ["--quick", "--no-progress", "--runs", "2", "--evaluations", "3000", "--dims", "8",
        "--search-runs", "2", "--es-populations", "6:36"]


def _npz(out) -> dict:
    files = sorted(p.relative_to(out) for p in out.rglob("*.npz"))
    loaded = {}
    for name in files:
        with np.load(out / name) as z:
            loaded[str(name)] = {k: z[k] for k in z.files}
    return loaded


def test_workers_change_no_result(tmp_path):
    outs = {w: tmp_path / f"workers{w}" for w in (1, 3)}
    choices = {w: fig3.main(ARGV + ["--workers", str(w), "--out", str(out)])["es_choice"]
               for w, out in outs.items()}
    assert choices[1] == choices[3]
    tables = [json.loads((out / "es_search.json").read_text()) for out in outs.values()]
    assert tables[0]["rows"] == tables[1]["rows"] and len(tables[0]["rows"]) == 2
    assert tables[0]["chosen"] == tables[1]["chosen"]
    alone, together = (_npz(out) for out in outs.values())
    assert len(alone) == 5 and alone.keys() == together.keys()  # 2 search + 3 final sets
    for name, arrays in alone.items():
        assert arrays.keys() == together[name].keys()
        for key, value in arrays.items():
            np.testing.assert_array_equal(value, together[name][key], err_msg=f"{name} {key}")
