"""Collect the Fig. 7 damping variants into one table and plot: balancing runs vs damping.

Reads ``results/fig7_pendulum`` (damping 0.01) and ``results/fig7_pendulum_damping*``
(made with ``experiments/fig7_pendulum.py --protocols paper --damping B``), protocol
``paper`` (one pair per update), and writes ``summary.json`` and ``sweep.png``.

    python experiments/pendulum_damping_sweep.py
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common  # noqa: E402

LABELS = {"sys_mpgpe": "SyS-MPGPE", "pgpe": "PGPE"}


def main(argv=None):
    parser = common.make_parser("pendulum_damping_sweep", __doc__, runs=10, evaluations=1)
    parser.add_argument("--results", type=Path, default=common.RESULTS_ROOT)
    args = common.parse_args(parser, argv)
    rows = []
    for folder in sorted(args.results.glob("fig7_pendulum*")):
        top = folder / "summary.json"
        if not top.exists():
            continue
        damping = json.loads(top.read_text())["meta"]["task"]["damping"]
        for algo in LABELS:
            f = folder / f"paper_{algo}.json"
            if not f.exists():
                continue
            s = json.loads(f.read_text())
            rows.append({"damping": damping, "algorithm": LABELS[algo], "runs": s["runs"],
                         "centre balancing": s["num_balancing_center"],
                         "best sample balancing": s["reach_best_so_far"]["reached"],
                         "final centre mean": s["final_center_reward"]["mean"],
                         "folder": folder.name})
    rows.sort(key=lambda r: (r["damping"], r["algorithm"]))
    if not rows:
        raise SystemExit(f"no Fig. 7 results under {args.results}")
    common.print_table(rows, title="Fig. 7 protocol (1 pair/update, 1e5 evaluations) vs damping")
    common.write_json(Path(args.out) / "summary.json", {"rows": rows, "meta": common.metadata(args)})

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for (algo, label), marker in zip(LABELS.items(), ("o", "s")):
        rr = [r for r in rows if r["algorithm"] == label]
        ax.plot([r["damping"] for r in rr], [r["centre balancing"] for r in rr], marker=marker,
                label=f"{label}: final centre balances")
        ax.plot([r["damping"] for r in rr], [r["best sample balancing"] for r in rr],
                marker=marker, ls=":", alpha=0.6, label=f"{label}: some sample balanced")
    ax.set_xlabel("joint damping b (N m s/rad)")
    ax.set_ylabel("runs out of 10")
    ax.set_ylim(-0.5, 10.5)
    ax.set_title("pendulum, paper protocol: runs that balance vs damping", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(Path(args.out) / "sweep.png")
    plt.close(fig)
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
