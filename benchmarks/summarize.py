"""Markdown tables from the benchmark JSON files (for docs/PERFORMANCE.md).

    python -m benchmarks.summarize                       # benchmarks/results/*-cpu.json
    python -m benchmarks.summarize --backend gpu
    python -m benchmarks.summarize --dir /tmp/results --backend cpu

Prints one section per result file found: the machine line and the main table.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def g(x, d=3):
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    x = float(x)
    if x != x:
        return "nan"
    if x == 0:
        return "0"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:.{d}g}"
    m, e = f"{x:.{d - 1}e}".split("e")
    return f"{m}·10^{int(e)}"


def table(rows, cols, heads=None):
    heads = heads or cols
    out = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(g(r.get(c)) if not isinstance(r.get(c), str) else r[c]
                                     for c in cols) + " |")
    return "\n".join(out)


def machine(doc):
    m = doc["machine"]
    src = m.get("jpgpe_source", {})
    commit = src.get("snapshot_of_commit") or src.get("git_commit")
    dirty = " (uncommitted changes)" if src.get("uncommitted_changes") else ""
    return (f"_{m['cpu_model']}, {m['cpu_usable']} cores; {m['backend']} {m['devices']}; "
            f"jax {m['versions']['jax']}; jpgpe {commit}{dirty}; {m['date_utc']}_")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dir", type=Path, default=HERE / "results")
    p.add_argument("--backend", default="cpu")
    args = p.parse_args(argv)

    def load(name):
        path = args.dir / f"{name}-{args.backend}.json"
        return json.loads(path.read_text()) if path.exists() else None

    d = load("paper_protocol")
    if d:
        print("### paper protocol\n" + machine(d) + "\n")
        print(table(d["rows"], ["strategy", "loop", "population", "updates", "compile_s",
                                "us_per_update", "iqr_s", "evals_per_s", "vs_PGPE"],
                    ["strategy", "loop", "pop.", "updates", "compile s", "µs/update",
                     "IQR s", "evals/s", "vs PGPE"]) + "\n")
    d = load("evosax")
    if d and not d.get("skipped"):
        print("### vs evosax\n" + machine(d) + "\n")
        print(table(d["rows"], ["variant", "compile_s", "us_per_update", "iqr_s", "evals_per_s"],
                    ["variant", "compile s", "µs/update", "IQR s", "evals/s"]) + "\n")
        rows = [{"ratio": k, **v} for k, v in d["ratios"].items()]
        print(table(rows, ["ratio", "median", "q1", "q3"]) + "\n")
    d = load("profile_step")
    if d:
        print("### step profile\n" + machine(d) + "\n")
        names = list(dict.fromkeys(r["strategy"] for r in d["rows"]))
        pieces = list(dict.fromkeys(r["piece"] for r in d["rows"] if r["piece"] != "harness"))
        by = {(r["strategy"], r["piece"]): r for r in d["rows"]}
        rows = []
        for piece in pieces:
            row = {"piece": piece}
            for s in names:
                r = by.get((s, piece))
                if r:
                    row[f"{s} µs"] = r["net_us_per_update"]
                    row[f"{s} %"] = 100 * r["share_of_full_step"] if r["share_of_full_step"] else None
            rows.append(row)
        cols = ["piece"] + [c for s in names for c in (f"{s} µs", f"{s} %")]
        print(table(rows, cols) + "\n")
        print(f"PRNG impls (µs/update): {d.get('prng_impls_us_per_update')}\n")
    d = load("large_batch")
    if d:
        print("### large batch\n" + machine(d) +
              f"\n\ncopy bandwidth {d['copy_bandwidth']['GB_per_s']:.3g} GB/s\n")
        print(table(d["rows"], ["strategy", "dim", "pairs", "updates", "us_per_update",
                                "evals_per_s", "achieved_GB_per_s", "fraction_of_copy_bw"],
                    ["strategy", "n", "pairs", "updates", "µs/update", "evals/s",
                     "GB/s (model)", "of copy bw"]) + "\n")
    d = load("compare_versions")
    if d:
        print("### compare versions\n" + machine(d) + "\n")
        print(table(d["rows"], ["variant", "us_per_update", "iqr_s", "evals_per_s"]) + "\n")
        rows = [{"ratio": k, **v} for k, v in d["ratios"].items()]
        print(table(rows, ["ratio", "median", "q1", "q3"]) + "\n")


if __name__ == "__main__":
    main()
