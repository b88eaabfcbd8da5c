"""Collect the Fig. 7 damping variants into one table and plot: balancing runs vs damping.

Reads our pole's Fig. 7 folders: ``results/fig7_pendulum_ours`` (damping 0.01) and
``results/fig7_pendulum_damping*`` (made with ``python -m experiments.figures.fig7_pendulum
--model ours --protocols paper --damping B``); folders of another model are skipped;
protocol ``paper`` (one pair per update), and writes ``summary.json`` and ``sweep.png``.

    python -m experiments.studies.pendulum_damping_sweep
"""
from __future__ import annotations

import json
from pathlib import Path

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, tables

ALGORITHMS = ("SysMPGPE", "PGPE")


def collect(results: Path) -> list[dict]:
    """One row per (Fig. 7 folder, algorithm) of the ``paper`` protocol, by damping."""
    rows = []
    for folder in sorted(results.glob("fig7_pendulum*")):
        top = folder / "summary.json"
        if not top.exists():
            continue
        task = json.loads(top.read_text())["meta"]["task"]
        if task.get("model", "ours") != "ours":  # our pole only (older folders: no model)
            continue
        damping = task["damping"]
        for name in ALGORITHMS:
            f = folder / f"paper_{presets.slug(name)}.json"
            if not f.exists():
                continue
            s = json.loads(f.read_text())
            rows.append({"damping": damping, "algorithm": presets.label(name),
                         "runs": s["runs"], "centre balancing": s["num_balancing_center"],
                         "best sample balancing": s["reach_best_so_far"]["reached"],
                         "final centre mean": s["final_center_reward"]["mean"],
                         "folder": folder.name})
    rows.sort(key=lambda r: (r["damping"], r["algorithm"]))
    return rows


def plot(path: Path, rows: list[dict]) -> None:
    """Runs whose final centre balances (and that sampled a balancing controller) vs damping."""
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for name, marker in zip(ALGORITHMS, ("o", "s")):
        label = presets.label(name)
        rr = [r for r in rows if r["algorithm"] == label]
        ax.plot([r["damping"] for r in rr], [r["centre balancing"] for r in rr], marker=marker,
                label=f"{label}: final centre balances")
        ax.plot([r["damping"] for r in rr], [r["best sample balancing"] for r in rr],
                marker=marker, ls=":", alpha=0.6, label=f"{label}: some sample balanced")
    most = max(r["runs"] for r in rows)
    ax.set_xlabel("joint damping b (N m s/rad)")
    ax.set_ylabel(f"runs out of {most}")
    ax.set_ylim(-0.5, most + 0.5)
    ax.set_title("pendulum, paper protocol: runs that balance vs damping", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def main(argv=None):
    fig7 = paper.FIGURES["fig7"]
    parser = cli.make_parser("pendulum_damping_sweep", __doc__, module=__spec__.name,
                             runs=fig7.runs, evaluations=1)
    parser.add_argument("--results", type=Path, default=records.RESULTS_ROOT,
                        help="folder holding the fig7_pendulum* result folders "
                             "(default results/)")
    args = cli.parse_args(parser, argv)
    rows = collect(args.results)
    if not rows:
        parser.error(f"no Fig. 7 results under {args.results}")
    tables.print_table(rows, title=f"Fig. 7 protocol (1 pair/update, "
                                   f"{fig7.evaluations:g} evaluations) vs damping")
    records.write_json(args.out / "summary.json",
                       {"rows": rows, "meta": records.metadata(args)})
    plot(args.out / "sweep.png", rows)
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
