"""Mutation testing of jpgpe's core with mutmut 3 (not in CI: it takes tens of minutes).

    pip install "mutmut==3.10.0"
    python -m tools.mutation                      # the sampled run documented in docs/TESTING.md
    python -m tools.mutation --rate 1             # every mutant (hours on two cores)
    python -m tools.mutation --files jpgpe/es.py  # one module
    python -m tools.mutation --survivors          # only the last run's survivors (new tests;
                                                  # the other verdicts are kept)
    python -m tools.mutation NAME ...             # only these mutants (as ``mutmut show``)
    python -m tools.mutation --report-only        # the table of the last run, no new run

What is mutated, which tests run and how, is ``[tool.mutmut]`` in pyproject.toml: the
strategies, distributions, normalisation, kernels, the loop and the checkpoints, against
the fast test files that exercise them. mutmut runs, for each mutant, only the tests that
called the mutated function while it collected its statistics, fastest first, stopping at
the first failure (``-x``), one process per mutant forked from a server that has imported
pytest only (a fork of a process with JAX's threads can deadlock), so each mutant's
process collects its tests and imports JAX itself.

This script adds three things around ``mutmut run``:

* **sampling**: per source file, the mutants whose names hash lowest (SHA-256 of the
  mutant's name), ``max(--min-per-file, ceil(--rate × N))`` of them (all of a file with
  fewer). The choice depends only on the names, so reruns test the same mutants;
* **JAX's persistent compilation cache** in ``build/mutants-jax-cache``: a mutant whose
  programs are unchanged loads them instead of compiling (a mutated program has another
  key, so it is always compiled afresh);
* **the report**: killed / survived / other per file, written to
  ``build/mutation-report.json``, with the diff of every survivor.

Options ``-n 0`` (pytest-xdist off per mutant) and ``-p no:cacheprovider`` come in through
``PYTEST_ADDOPTS`` so that mutmut's statistics run may still use two xdist workers.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MUTANTS = ROOT / "build" / "mutants"
CACHE = ROOT / "build" / "mutants-jax-cache"
REPORT = ROOT / "build" / "mutation-report.json"

#: mutmut's exit codes as this report counts them (a timeout is a kill: the mutant hangs)
KILLED = {1, 3, 36, 24, -24, 152, 255}
SURVIVED = {0}

GENERATE = """
import os
from mutmut.__main__ import copy_src_dir, copy_also_copy_files, create_mutants, \
    setup_source_paths, store_lines_covered_by_tests
from mutmut.configuration import get_mutants_dir
from mutmut.mutation.trampoline import set_mutant_under_test
set_mutant_under_test("mutant_generation")
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir(); copy_also_copy_files(); setup_source_paths(); store_lines_covered_by_tests()
print(create_mutants(2))
"""


def environment() -> dict:
    env = dict(os.environ)
    env.update(
        PYTEST_ADDOPTS=" ".join(filter(None, [env.get("PYTEST_ADDOPTS", ""), "-n 0",
                                              "-p no:cacheprovider"])),
        JAX_PLATFORMS=env.get("JAX_PLATFORMS", "cpu"),
        JAX_COMPILATION_CACHE_DIR=str(CACHE),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1",
        MPLBACKEND="Agg",
    )
    return env


def metas() -> dict[str, dict]:
    """``{source file: its mutmut meta data}`` of the generated mutants."""
    out = {}
    for meta in sorted(MUTANTS.rglob("*.py.meta")):
        data = json.loads(meta.read_text())
        if data["exit_code_by_key"]:
            out[meta.relative_to(MUTANTS).as_posix()[: -len(".meta")]] = data
    return out


def sample(names: list[str], rate: float, min_per_file: int) -> list[str]:
    """The mutants of one file this run tests: the lowest SHA-256 hashes of their names."""
    take = min(len(names), max(min_per_file, math.ceil(rate * len(names))))
    return sorted(names, key=lambda n: hashlib.sha256(n.encode()).hexdigest())[:take]


def chosen(files: list[str] | None, rate: float, min_per_file: int) -> dict[str, list[str]]:
    return {f: sample(sorted(m["exit_code_by_key"]), rate, min_per_file)
            for f, m in metas().items() if not files or f in files}


def report(selection: dict[str, list[str]], env: dict) -> dict:
    """Counts per file for the selected mutants, the survivors' diffs; printed and saved."""
    data, rows, survivors = metas(), [], {}
    for f, names in selection.items():
        codes = data[f]["exit_code_by_key"]
        c = Counter("killed" if codes[n] in KILLED else "survived" if codes[n] in SURVIVED
                    else "not run" if codes[n] is None else f"other ({codes[n]})" for n in names)
        rows.append({"file": f, "mutants": len(codes), "sampled": len(names), **c})
        for n in names:
            if codes[n] in SURVIVED:
                diff = subprocess.run(["mutmut", "show", n], cwd=ROOT, env=env,
                                      capture_output=True, text=True).stdout
                survivors[n] = diff
    total = Counter()
    for r in rows:
        total.update({k: v for k, v in r.items() if isinstance(v, int)})
    print(f"{'file':32s} {'mutants':>7s} {'sampled':>7s} {'killed':>6s} {'survived':>8s}  other")
    for r in rows + [{"file": "all", **total}]:
        other = {k: v for k, v in r.items() if k not in (
            "file", "mutants", "sampled", "killed", "survived")}
        print(f"{r['file']:32s} {r['mutants']:7d} {r['sampled']:7d} {r.get('killed', 0):6d} "
              f"{r.get('survived', 0):8d}  {other or ''}")
    doc = {"rows": rows, "total": dict(total), "survivors": survivors}
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(doc, indent=1))
    print(f"{len(survivors)} survivors; diffs in {REPORT.relative_to(ROOT)}")
    return doc


def keep_verdicts(before: dict[str, dict], rerun: set[str]) -> None:
    """Put back the verdicts that ``mutmut run`` forgot for mutants it did not test.

    mutmut resets the results of every function that an edited test file reaches, so a
    ``--survivors`` run after adding tests would leave the earlier kills "not run". Tests
    are only added between the two runs, so a kill stays a kill.
    """
    for meta in sorted(MUTANTS.rglob("*.py.meta")):
        f = meta.relative_to(MUTANTS).as_posix()[: -len(".meta")]
        data = json.loads(meta.read_text())
        codes, old = data["exit_code_by_key"], before.get(f, {})
        lost = [n for n, c in codes.items() if c is None and old.get(n) is not None
                and n not in rerun]
        if lost:
            codes.update({n: old[n] for n in lost})
            meta.write_text(json.dumps(data, indent=4))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=0.1, help="fraction of each file's mutants")
    p.add_argument("--min-per-file", type=int, default=10)
    p.add_argument("--files", default=None,
                   help="comma-separated source files (as jpgpe/es.py); default: all mutated")
    p.add_argument("--max-children", type=int, default=2, help="mutants tested at once")
    p.add_argument("--survivors", action="store_true",
                   help="test again only the sampled mutants that survived (or had no tests)")
    p.add_argument("names", nargs="*", help="test only these mutants (mutmut's names)")
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    env = environment()
    files = args.files.split(",") if args.files else None
    t0 = time.perf_counter()
    if not args.report_only:
        subprocess.run([sys.executable, "-c", GENERATE], cwd=ROOT, env=env, check=True)
        selection = chosen(files, args.rate, args.min_per_file)
        names = [n for ns in selection.values() for n in ns]
        if args.survivors:  # survived, or no test reached it; not the mutants never run
            codes = {n: c for m in metas().values() for n, c in m["exit_code_by_key"].items()}
            names = [n for n in names if codes[n] is not None and codes[n] not in KILLED]
        if args.names:
            names = args.names
        print(f"testing {len(names)} mutants of {len(selection)} files", flush=True)
        before = {f: dict(m["exit_code_by_key"]) for f, m in metas().items()}
        subprocess.run(["mutmut", "run", "--max-children", str(args.max_children), *names],
                       cwd=ROOT, env=env)
        if args.survivors or args.names:
            keep_verdicts(before, set(names))
    selection = chosen(files, args.rate, args.min_per_file)
    report(selection, env)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
