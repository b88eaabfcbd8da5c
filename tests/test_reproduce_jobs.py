"""``reproduce --jobs N``: figures in child processes, at most N at a time, rows in order."""
import json
import time
from pathlib import Path

from experiments import reproduce
from experiments.lib import jobs

CHILD = """
import json, sys, time
fig, summary, seconds, code = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
open(summary + ".start", "w").write(repr(time.time()))
time.sleep(seconds)
if code == 0:
    json.dump({"figures": [{"figure": fig, "status": "ok", "wall_s": seconds,
                            "result": "r-" + fig}]}, open(summary, "w"))
open(summary + ".end", "w").write(repr(time.time()))
sys.exit(code)
"""


def _fake(plan):
    """A command builder: figure -> (seconds asleep, exit code)."""
    return lambda fig, summary: ["-c", CHILD, fig, str(summary), str(plan[fig][0]),
                                 str(plan[fig][1])]


def _intervals(scratch: Path, figs):
    return {f: (float((scratch / f"{f}.json.start").read_text()),
                float((scratch / f"{f}.json.end").read_text())) for f in figs}


def test_rows_come_back_in_the_asked_order_with_failures_named(tmp_path):
    plan = {"fig2": (0.2, 0), "fig5": (0.1, 3), "fig7": (0.4, 0)}
    rows = jobs.run_figures(["fig2", "fig5", "fig7"], 2, _fake(plan),
                            lambda fig: tmp_path / fig / "reproduce.log", tmp_path)
    assert [r["figure"] for r in rows] == ["fig2", "fig5", "fig7"]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[0]["result"] == "r-fig2" and "exit 3" in rows[1]["result"]
    assert all(r["process_wall_s"] >= plan[r["figure"]][0] for r in rows)
    assert (tmp_path / "fig5" / "reproduce.log").exists()


def test_at_most_jobs_children_at_once(tmp_path):
    figs = ["fig2", "fig3", "fig4", "fig5"]
    start = time.time()
    jobs.run_figures(figs, 2, _fake({f: (0.6, 0) for f in figs}),
                     lambda fig: tmp_path / f"{fig}.log", tmp_path)
    spans = _intervals(tmp_path, figs)
    for t in [s for s, _ in spans.values()]:
        assert sum(s <= t < e for s, e in spans.values()) <= 2
    overlapping = [(a, b) for a in figs for b in figs
                   if a < b and spans[a][0] < spans[b][1] and spans[b][0] < spans[a][1]]
    assert overlapping, "two children should have run at the same time"
    assert time.time() - start < 4 * 0.6 + 3.0


def test_children_get_a_share_of_gpu_memory_unless_told(monkeypatch):
    for name in jobs._ALLOCATION_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    assert jobs.child_env(4)["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.225"
    monkeypatch.setenv("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    assert "XLA_PYTHON_CLIENT_MEM_FRACTION" not in jobs.child_env(4)


def test_long_figures_start_first():
    assert jobs.start_order(["fig2", "fig8", "fig7", "fig3"]) == ["fig7", "fig3", "fig2", "fig8"]


def test_a_child_gets_the_parents_options(tmp_path):
    args = reproduce.build_parser().parse_args(
        ["--quick", "--seed", "3", "--runs", "5", "--evaluations", "700", "--jobs", "2",
         "--compile-cache", str(tmp_path / "xla")])
    argv = reproduce.child_argv("fig4", args, tmp_path, tmp_path / "s.json")
    child = reproduce.build_parser().parse_args(argv[2:])
    assert argv[:2] == ["-m", "experiments.reproduce"]
    assert (child.only, child.seed, child.runs, child.evaluations, child.quick) == \
        (["fig4"], 3, 5, 700, True)
    assert child.compile_cache == tmp_path / "xla" and child.jobs == 1
    assert child.no_progress and child.out_root == tmp_path
