"""Run every figure of the paper (Figs. 2-6 Rastrigin, Figs. 7-8 pendulum) and print a table.

    python experiments/reproduce.py --quick          # tiny versions, a few minutes on 2 cores
    python experiments/reproduce.py                  # paper sizes (hours on a CPU; use a GPU)
    python experiments/reproduce.py --only fig2,fig6 --runs 20

Each figure is the module ``experiments.fig<N>_*`` with a ``main(argv) -> dict`` function;
its files go to ``<--out-root>/<experiment>/`` (default ``results/``, or
``results/_scratch/`` with --quick, which git ignores). The pendulum figures are imported
only if their modules exist and import (they need MuJoCo/MJX); otherwise they are reported
as skipped. A figure that fails is reported and the others still run; the exit status is
1 if any failed.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
import traceback
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments import common

FIGURES = ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8"]
# Known module names first; any other experiments/fig<N>_*.py is found by globbing.
KNOWN = {
    "fig2": ["fig2_rastrigin_max"],
    "fig3": ["fig3_rastrigin_min"],
    "fig4": ["fig4_rastrigin_max_es"],
    "fig5": ["fig5_meta_params"],
    "fig6": ["fig6_dimensions"],
    "fig7": ["fig7_pendulum"],
    "fig8": ["fig8_pendulum_slice", "fig8_landscape"],
}
HELPERS = {"fig3_evosax_compare"}  # fig-prefixed modules that are not figures


def find_module(fig: str) -> str | None:
    """The module name of a figure: a known name if its file exists, else the first glob."""
    here = Path(__file__).resolve().parent
    for name in KNOWN.get(fig, []):
        if (here / f"{name}.py").exists():
            return name
    for path in sorted(here.glob(f"{fig}_*.py")):
        if path.stem not in HELPERS:
            return path.stem
    return None


def headline(fig: str, result: dict) -> str:
    """A one-line measured result of a figure, for the final table."""
    rows = result.get("rows") or []
    parts = []
    if fig in ("fig2", "fig4"):
        for r in rows:
            parts.append(f"{r.get('algorithm')}: {common._fmt(r.get('final_best'))} of max, "
                         f"reached {r.get('reached', '-')}")
    elif fig == "fig3":
        for r in rows:
            parts.append(f"{r.get('algorithm')}: final best {common._fmt(r.get('final_best'))}")
    elif fig == "fig5":
        ok = sum(1 for r in rows if str(r.get("reached", "0/")).split("/")[0] not in ("0", ""))
        parts.append(f"{ok}/{len(rows)} settings with a run reaching the maximum")
        reach = [r["reach_mean"] for r in rows if r.get("reach_mean")]
        if reach:
            parts.append(f"mean evaluations to reach {min(reach):.3g}..{max(reach):.3g}")
    elif fig == "fig6":
        for r in rows:
            parts.append(f"n={r['dims']}: {r['reached']} reached, mean "
                         f"{common._fmt(r.get('evals_mean'))} evals")
        g = result.get("growth_per_10x_dims")
        parts.append(f"growth {common._fmt(g)}x per 10x n")
    else:
        for r in rows[:4]:
            keys = [k for k in r if isinstance(r[k], (int, float, str))][:4]
            parts.append(", ".join(f"{k}={common._fmt(r[k])}" for k in keys))
    return "; ".join(parts) if parts else "(no rows)"


PAPER_CLAIMS = {
    "fig2": "200-D maximise, 0.0125/0.00625 (MPGPE 0.025/0.0125): SyS-MPGPE reaches a global "
            "maximum in about 1.5e5 evaluations; PGPE converges to a suboptimal solution; MPGPE "
            "is slow at the start and does not find a global maximum within the budget",
    "fig3": "200-D minimise, 0.2/0.1, ES population searched in (6,36)..(600,3600): "
            "SyS-MPGPE ~ PGPE, both better than ES",
    "fig4": "200-D maximise, 0.2/0.1: SyS-MPGPE >> ES >~ PGPE",
    "fig5": "200-D maximise, several meta-parameters: finding an optimum is robust to the "
            "choice, the time to converge varies substantially",
    "fig6": "20..2000-D maximise, meta-parameters halved per 10x n: evaluations to converge "
            "grow about 6.5x per 10x dimensions",
}


def _load(path: Path):
    import json
    return json.loads(path.read_text()) if path.exists() else None


def _machine(meta: dict) -> str:
    m = meta.get("machine", {})
    dev = m.get("device") if m.get("jax_backend") != "cpu" else f"CPU {m.get('cpu')}"
    return f"{dev} (jax {meta.get('versions', {}).get('jax')}, {m.get('jax_backend')})"


def claims_markdown(root: Path) -> str:
    """A markdown table, paper claim vs measured, from the summaries under ``root``."""
    lines = ["| figure | paper | measured (ours) | machine, command |", "|---|---|---|---|"]
    for fig in ("fig2", "fig3", "fig4", "fig5", "fig6"):
        name = find_module(fig)
        summ = _load(root / name / "summary.json") if name else None
        if summ is None:
            lines.append(f"| {fig} | {PAPER_CLAIMS[fig]} | not run | |")
            continue
        rows, meta = summ["rows"], summ["meta"]
        if fig in ("fig2", "fig4"):
            parts = [f"{r['algorithm']}: best {r['final_best']:.4f} of max (centre "
                     f"{r['final_center']:.4f}), reached {r['reached']}"
                     + (f" at {r['reach_mean']:.3g} [{r['reach_min']:.3g}, {r['reach_max']:.3g}]"
                        if r.get("reach_mean") else "") for r in rows]
        elif fig == "fig3":
            parts = [f"{r['algorithm']}: final best {r['final_best']:.4g} ± "
                     f"{r['final_best_std']:.3g}, reached {r['reached']}" for r in rows]
        elif fig == "fig5":
            parts = [f"{r['lr_mu=lr_sigma']:g}/{r['lr_pi']:g}: {r['reached']}"
                     + (f" at {r['reach_mean']:.3g}" if r.get("reach_mean") else
                        f" (best {r['final_best']:.4f})") for r in rows]
        else:
            g = summ["growth_per_10x_dims"]
            parts = [f"n={r['dims']}: {r['reached']} at {common._fmt(r['evals_mean'])} "
                     f"[{common._fmt(r['evals_min'])}, {common._fmt(r['evals_max'])}]"
                     for r in rows]
            parts.append(f"growth per 10x n: {common._fmt(g['fit_mean'])}x (fit of the means)")
        if fig in ("fig3", "fig4") and summ.get("es_choice"):
            parts.append(f"ES chosen: ({summ['es_choice'][0]},{summ['es_choice'][1]}) "
                         f"{summ['es_choice'][2]}")
        runs = rows[0].get("runs") if rows else "?"
        lines.append(f"| {fig} | {PAPER_CLAIMS[fig]} | " + "<br>".join(parts) +
                     f" | {_machine(meta)}, {runs} runs; `{meta.get('command')}` |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiny versions of every figure")
    p.add_argument("--only", default=None, help="comma-separated figures, e.g. fig2,fig6")
    p.add_argument("--skip", default="", help="comma-separated figures to leave out")
    p.add_argument("--out-root", type=Path, default=None,
                   help="parent folder of the figures' outputs (default results/, or "
                        "results/_scratch/ with --quick)")
    p.add_argument("--seed", type=common.nonnegative_int, default=0, help="PRNG seed")
    p.add_argument("--runs", type=common.positive_int, default=None,
                   help="runs per algorithm for every figure (default: each figure's own)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--summary", type=Path, default=None, help="also write the table as JSON here")
    p.add_argument("--claims", action="store_true",
                   help="run nothing: print the claims table (markdown) from the results "
                        "under --out-root")
    args = p.parse_args(argv)
    if args.claims:
        print(claims_markdown(args.out_root or common.RESULTS_ROOT))
        return 0

    def figs(text):
        items = [t.strip().lower() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in FIGURES]
        if bad:
            p.error(f"unknown figure(s) {bad}; choose from {', '.join(FIGURES)}")
        return items

    selected = figs(args.only) if args.only else list(FIGURES)
    selected = [f for f in selected if f not in set(figs(args.skip))]
    root = args.out_root or (common.RESULTS_ROOT / "_scratch" if args.quick else common.RESULTS_ROOT)

    table, failed = [], False
    for fig in selected:
        name = find_module(fig)
        if name is None:
            table.append({"figure": fig, "status": "skipped", "wall_s": None,
                          "result": "no module experiments/" + fig + "_*.py"})
            continue
        try:
            module = importlib.import_module(f"experiments.{name}")
        except Exception as e:  # e.g. MuJoCo missing for the pendulum
            table.append({"figure": fig, "status": "skipped", "wall_s": None,
                          "result": f"import failed: {type(e).__name__}: {e}"})
            continue
        fig_argv = ["--seed", str(args.seed), "--out", str(root / name)]
        fig_argv += ["--quick"] if args.quick else []
        fig_argv += ["--runs", str(args.runs)] if args.runs else []
        fig_argv += ["--no-progress"] if args.no_progress else []
        print(f"\n######## {fig}: python -m experiments.{name} {' '.join(fig_argv)}", flush=True)
        t0 = time.perf_counter()
        try:
            result = module.main(fig_argv) or {}
            status, text = "ok", headline(fig, result)
        except SystemExit as e:  # argparse errors inside a figure
            status, text, failed = "failed", f"exit {e.code}", True
        except Exception as e:
            traceback.print_exc()
            status, text, failed = "failed", f"{type(e).__name__}: {e}", True
        table.append({"figure": fig, "status": status,
                      "wall_s": round(time.perf_counter() - t0, 1), "result": text})

    print("\n" + "=" * 80)
    common.print_table(table, columns=["figure", "status", "wall_s", "result"],
                       title="reproduce: results" + (" (--quick: tiny sizes, not the paper's)"
                                                     if args.quick else ""))
    print(f"outputs under {root}/")
    if args.summary:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        common.write_json(args.summary, {"figures": table, "quick": args.quick,
                                         "meta": common.metadata(None)})
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
