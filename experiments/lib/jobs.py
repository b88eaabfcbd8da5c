"""Figures in parallel processes: ``python -m experiments.reproduce --jobs N``.

Each figure runs as its own ``python -m experiments.reproduce --only <fig>`` child, at most
``N`` at a time, so one figure compiles while another computes. A child writes its table
row to a JSON summary and its output to ``<experiment>/reproduce.log`` beside its results;
the parent collects the rows in the order the figures were asked for. On a GPU the
children share the device: each may take ``0.9 / N`` of its memory unless the environment
already says how JAX should allocate.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

#: start the long figures first, so the short ones fill in around them
LONGEST_FIRST = ("fig7", "fig6", "fig4", "fig3", "fig2", "fig5", "fig8")

_ALLOCATION_VARIABLES = ("XLA_PYTHON_CLIENT_MEM_FRACTION", "XLA_PYTHON_CLIENT_PREALLOCATE",
                         "XLA_PYTHON_CLIENT_ALLOCATOR")


def child_env(jobs: int) -> dict:
    """The environment of a child: this one, plus a GPU memory share if none is set."""
    env = dict(os.environ)
    if not any(name in env for name in _ALLOCATION_VARIABLES):
        env["XLA_PYTHON_CLIENT_MEM_FRACTION"] = f"{0.9 / jobs:.3f}"
    return env


def start_order(figures: Sequence[str]) -> list[str]:
    """``figures`` with the known long ones first (the rest keep their order)."""
    rank = {fig: i for i, fig in enumerate(LONGEST_FIRST)}
    return sorted(figures, key=lambda fig: rank.get(fig, len(rank)))


def _row(fig: str, code: int, seconds: float, summary: Path, log: Path) -> dict:
    """The child's table row from its summary, or a failed row naming its log."""
    try:
        row = json.loads(summary.read_text())["figures"][0]
    except (OSError, ValueError, KeyError, IndexError):
        row = {"figure": fig, "status": "failed", "result": f"exit {code}, see {log}"}
    row["process_wall_s"] = round(seconds, 1)
    return row


def run_figures(figures: Sequence[str], jobs: int, command: Callable[[str, Path], list[str]],
                log_of: Callable[[str], Path], scratch: Path) -> list[dict]:
    """Run ``command(fig, summary_path)`` for every figure, ``jobs`` at a time.

    Returns one row per figure (the child's reproduce row plus ``process_wall_s``), in the
    order of ``figures``; prints a line as each figure finishes.
    """
    queue, running, rows = start_order(figures), {}, {}
    env = child_env(jobs)
    while queue or running:
        while queue and len(running) < jobs:
            fig = queue.pop(0)
            summary, log = scratch / f"{fig}.json", log_of(fig)
            log.parent.mkdir(parents=True, exist_ok=True)
            with open(log, "w") as out:
                proc = subprocess.Popen([sys.executable, *command(fig, summary)], env=env,
                                        stdout=out, stderr=subprocess.STDOUT)
            running[fig] = (proc, time.perf_counter(), summary, log)
            print(f"[reproduce] {fig}: started (log {log})", flush=True)
        for fig, (proc, t0, summary, log) in list(running.items()):
            if proc.poll() is not None:
                rows[fig] = _row(fig, proc.returncode, time.perf_counter() - t0, summary, log)
                del running[fig]
                print(f"[reproduce] {fig}: {rows[fig]['status']} after "
                      f"{rows[fig]['process_wall_s']} s", flush=True)
        time.sleep(0.2)
    return [rows[fig] for fig in figures]
