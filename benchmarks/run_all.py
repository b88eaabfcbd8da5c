"""Run every benchmark in this package, one after another, each in its own process.

    python -m benchmarks.run_all --quick            # CI size; JSON into a temporary folder
    python -m benchmarks.run_all --out DIR          # default sizes, JSON into DIR
    python -m benchmarks.run_all --only evosax,paper_protocol

Without ``--out``, default-size runs write into ``benchmarks/results/`` (the committed
``<name>-<backend>.json`` files) and ``--quick`` runs into a fresh temporary folder, so a
quick run never overwrites the full-size results. Each runs as ``python -m
benchmarks.<module>`` from the repository root. ``bench_pendulum`` runs too when it is
present (its own output is a folder: ``<out>/pendulum``). ``bench_end_to_end`` (the whole
paper reproduction: minutes with --quick, hours at paper size on a CPU) runs only when
asked for, by ``--end-to-end`` or by naming it in ``--only``. Exits non-zero if a
benchmark failed; prints a summary of each one's exit status and wall time.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: (name, module in this package, takes a JSON path (True) or a folder (False) as --out,
#: extra arguments)
BENCHMARKS = [
    ("user_loop", "bench_user_loop", True, []),
    ("rng", "bench_rng", True, []),
    ("rl", "bench_rl", True, []),
    ("scaling", "bench_scaling", True, []),
    ("paper_protocol", "bench_paper_protocol", True, []),
    ("evosax", "bench_evosax", True, []),
    ("large_batch", "bench_large_batch", True, []),
    ("profile_step", "profile_step", True, []),
    ("microbench", "microbench", True, ["all"]),
    ("compare_versions", "compare_versions", True, []),
    ("pendulum", "bench_pendulum", False, []),
    ("end_to_end", "bench_end_to_end", True, []),
]
#: run only when asked for (--end-to-end, or named in --only): they take much longer
OPT_IN = {"end_to_end"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="CI-sized runs")
    p.add_argument("--out", type=Path, default=None, help="folder for the results")
    p.add_argument("--only", default=None, help="comma list of names: " +
                   ",".join(b[0] for b in BENCHMARKS))
    p.add_argument("--timeout", type=float, default=1800, help="seconds per benchmark")
    p.add_argument("--end-to-end", action="store_true",
                   help="also run " + ", ".join(sorted(OPT_IN)) + " (off by default: slow)")
    args = p.parse_args(argv)
    out = args.out
    if out is None:
        out = Path(tempfile.mkdtemp(prefix="jpgpe-bench-")) if args.quick else None
    only = set(args.only.split(",")) if args.only else None
    summary = []
    for name, module, json_out, extra in BENCHMARKS:
        if only and name not in only:
            continue
        if name in OPT_IN and not (args.end_to_end or only):  # unless asked for
            continue
        if not (HERE / f"{module}.py").exists():
            summary.append((name, "absent", 0.0))
            continue
        cmd = [sys.executable, "-m", f"benchmarks.{module}", *extra]
        cmd += ["--quick"] if args.quick else []
        if out is not None:  # else each benchmark's own default
            cmd += ["--out", str((out if json_out else out / name).resolve())]
        print(f"\n=== {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        try:
            rc = subprocess.run(cmd, timeout=args.timeout, cwd=HERE.parent).returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
        summary.append((name, rc, time.perf_counter() - t0))
    print("\n=== summary" + (f" (results in {out})" if out is not None else ""))
    for name, rc, sec in summary:
        print(f"  {name:15s} {('ok' if rc == 0 else rc)!s:8s} {sec:7.1f} s")
    return 0 if all(rc in (0, "absent") for _, rc, _ in summary) else 1


if __name__ == "__main__":
    sys.exit(main())
