"""Run every figure of the paper (Figs. 2-6 Rastrigin, Figs. 7-8 pendulum) and print a table.

    python -m experiments.reproduce --quick          # tiny versions, a few minutes on 2 cores
    python -m experiments.reproduce                  # paper sizes (hours on a CPU; use a GPU)
    python -m experiments.reproduce --only fig2,fig6 --runs 20
    python -m experiments.reproduce --jobs 4         # four figures at a time, in processes
    python -m experiments.reproduce --claims         # paper claim vs measured, from results/

Each figure is the module named in :data:`FIGURES`, with a ``main(argv) -> dict``
function; its files go to ``<--out-root>/<experiment>/`` (default ``results/``, or
``results/_scratch/`` with --quick, which git ignores), the experiment being the module's
last name. A figure whose module does not import (the pendulum figures need MuJoCo/MJX) is
reported as skipped. A figure that fails is reported and the others still run; the exit
status is 1 if any failed.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

from experiments import paper
from experiments.lib import cli, jobs, records, tables

#: figure -> the module that makes it
FIGURES = {
    "fig2": "experiments.figures.fig2_rastrigin_max",
    "fig3": "experiments.figures.fig3_rastrigin_min",
    "fig4": "experiments.figures.fig4_rastrigin_max_es",
    "fig5": "experiments.figures.fig5_meta_params",
    "fig6": "experiments.figures.fig6_dimensions",
    "fig7": "experiments.figures.fig7_pendulum",
    "fig8": "experiments.figures.fig8_pendulum_slice",
}
RASTRIGIN_FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6")


def experiment_of(fig: str) -> str:
    """The experiment (results folder) name of a figure: its module's last name."""
    return FIGURES[fig].rsplit(".", 1)[1]


def _rates(name: str, fig: str) -> str:
    r = paper.FIGURES[fig].rates[name]
    return f"{r['lr_mu']:g}/{r['lr_pi']:g}"


def _es_range() -> str:
    (mu0, lam0), (mu1, lam1) = paper.ES_POPULATIONS[0], paper.ES_POPULATIONS[-1]
    return f"({mu0},{lam0})..({mu1},{lam1})"


PAPER_CLAIMS = {
    "fig2": f"200-D maximise, {_rates('SysMPGPE', 'fig2')} (MPGPE {_rates('MPGPE', 'fig2')}): "
            "SyS-MPGPE reaches a global maximum in about 1.5e5 evaluations; PGPE converges to "
            "a suboptimal solution; MPGPE is slow at the start and does not find a global "
            "maximum within the budget",
    "fig3": f"200-D minimise, {_rates('SysMPGPE', 'fig3')}, ES population searched in "
            f"{_es_range()}: SyS-MPGPE ~ PGPE, both better than ES",
    "fig4": f"200-D maximise, {_rates('SysMPGPE', 'fig4')}: SyS-MPGPE >> ES >~ PGPE",
    "fig5": "200-D maximise, several meta-parameters: finding an optimum is robust to the "
            "choice, the time to converge varies substantially",
    "fig6": "20..2000-D maximise, meta-parameters halved per 10x n: evaluations to converge "
            "grow about 6.5x per 10x dimensions",
}


# --------------------------------------------------------------------------- tables

#: figures whose --quick sizes are too small to show anything (the pendulum never balances)
SMOKE_ONLY = ("fig7", "fig8")

#: the label of every --quick row (its sizes test the code, not the paper's claims), and
#: that of the SMOKE_ONLY figures
SMOKE_LABEL = "smoke test (tiny sizes, not a result): "
SMOKE_ZEROS = "smoke test (tiny sizes: zeros expected, not a result): "

#: characters per line of the final table's result column (longer results wrap)
RESULT_WIDTH = 72


def headline(fig: str, result: dict) -> str:
    """A one-line measured result of a figure, for the final table."""
    rows, fmt = result.get("rows") or [], tables.fmt
    parts = []
    if fig in ("fig2", "fig4"):
        parts = [f"{r.get('algorithm')}: {fmt(r.get('final_best'))} of max, "
                 f"reached {r.get('reached', '-')}" for r in rows]
    elif fig == "fig3":
        parts = [f"{r.get('algorithm')}: final best {fmt(r.get('final_best'))}" for r in rows]
    elif fig == "fig5":
        ok = sum(1 for r in rows if str(r.get("reached", "0/")).split("/")[0] not in ("0", ""))
        parts.append(f"{ok}/{len(rows)} settings with a run reaching the maximum")
        reach = [r["reach_mean"] for r in rows if r.get("reach_mean")]
        if reach:
            parts.append(f"mean evaluations to reach {min(reach):.3g}..{max(reach):.3g}")
    elif fig == "fig7":
        parts = [f"{r.get('protocol')} {r.get('algorithm')} ({r.get('pairs')} pairs): centre "
                 f"balancing {r.get('centre balancing')}, best sample "
                 f"{r.get('best sample balancing')}" for r in rows]
    elif fig == "fig6":
        parts = [f"n={r['dims']}: {r['reached']} reached, mean "
                 f"{fmt(r.get('evals_mean'))} evals" for r in rows]
        parts.append(f"growth {fmt(result.get('growth_per_10x_dims'))}x per 10x n")
    else:
        for r in rows[:4]:
            keys = [k for k in r if isinstance(r[k], (int, float, str))][:4]
            parts.append(", ".join(f"{k}={fmt(r[k])}" for k in keys))
    return "; ".join(parts) if parts else "(no rows)"


def _machine(meta: dict) -> str:
    m = meta.get("machine", {})
    dev = m.get("device") if m.get("jax_backend") != "cpu" else f"CPU {m.get('cpu')}"
    return f"{dev} (jax {meta.get('versions', {}).get('jax')}, {m.get('jax_backend')})"


def _measured(fig: str, summ: dict) -> list[str]:
    """The measured side of a figure's claims row, from its summary.json."""
    rows, fmt = summ["rows"], tables.fmt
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
        parts = [f"n={r['dims']}: {r['reached']} at {fmt(r['evals_mean'])} "
                 f"[{fmt(r['evals_min'])}, {fmt(r['evals_max'])}]" for r in rows]
        parts.append(f"growth per 10x n: {fmt(summ['growth_per_10x_dims']['fit_mean'])}x "
                     "(fit of the means)")
    if fig in ("fig3", "fig4") and summ.get("es_choice"):
        mu, lam, recomb = summ["es_choice"]
        parts.append(f"ES chosen: ({mu},{lam}) {recomb}")
    return parts


def claims_markdown(root: Path) -> str:
    """A markdown table, paper claim vs measured, from the summaries under ``root``."""
    lines = ["| figure | paper | measured (ours) | machine, command |", "|---|---|---|---|"]
    for fig in RASTRIGIN_FIGURES:
        path = root / experiment_of(fig) / "summary.json"
        if not path.exists():
            lines.append(f"| {fig} | {PAPER_CLAIMS[fig]} | not run | |")
            continue
        summ = json.loads(path.read_text())
        meta, rows = summ["meta"], summ["rows"]
        runs = rows[0].get("runs") if rows else "?"
        lines.append(f"| {fig} | {PAPER_CLAIMS[fig]} | " + "<br>".join(_measured(fig, summ))
                     + f" | {_machine(meta)}, {runs} runs; `{meta.get('command')}` |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- running


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiny versions of every figure")
    p.add_argument("--only", type=figure_list, default=None,
                   help=f"comma-separated figures, e.g. fig2,fig6 (of {','.join(FIGURES)})")
    p.add_argument("--skip", type=figure_list, default=[],
                   help="comma-separated figures to leave out")
    p.add_argument("--out-root", type=Path, default=None,
                   help="parent folder of the figures' outputs (default results/, or "
                        "results/_scratch/ with --quick)")
    p.add_argument("--seed", type=cli.nonnegative_int, default=0, help="PRNG seed")
    p.add_argument("--runs", type=cli.positive_int, default=None,
                   help="runs per algorithm for every figure (default: each figure's own)")
    p.add_argument("--evaluations", type=cli.positive_int, default=None,
                   help="evaluations per run for every figure (default: each figure's own)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    cli.add_compile_cache_option(p)
    p.add_argument("--jobs", type=cli.positive_int, default=1,
                   help="figures run at once, each in its own process (default 1: one after "
                        "another in this process); its output goes to <experiment>/reproduce.log")
    p.add_argument("--summary", type=Path, default=None, help="also write the table as JSON here")
    p.add_argument("--claims", action="store_true",
                   help="run nothing: print the claims table (markdown) from the results "
                        "under --out-root")
    return p


def figure_list(text: str) -> list[str]:
    """argparse type: comma-separated figure names out of :data:`FIGURES`."""
    items = [t.strip().lower() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in FIGURES]
    if bad or not items:
        raise argparse.ArgumentTypeError(
            f"unknown figure(s) {bad or text!r}; choose from {', '.join(FIGURES)}")
    return items


def figure_argv(args, out: Path) -> list[str]:
    """The command line a figure gets from reproduce's options."""
    argv = ["--seed", str(args.seed), "--out", str(out)]
    argv += ["--quick"] if args.quick else []
    argv += ["--runs", str(args.runs)] if args.runs else []
    argv += ["--evaluations", str(args.evaluations)] if args.evaluations else []
    argv += ["--no-progress"] if args.no_progress else []
    return argv


def child_argv(fig: str, args, root: Path, summary: Path) -> list[str]:
    """The command line (after ``python``) of one figure's own reproduce process."""
    argv = ["-m", "experiments.reproduce", "--only", fig, "--out-root", str(root),
            "--summary", str(summary), "--seed", str(args.seed), "--no-progress"]
    argv += ["--quick"] if args.quick else []
    argv += ["--runs", str(args.runs)] if args.runs else []
    argv += ["--evaluations", str(args.evaluations)] if args.evaluations else []
    argv += ["--compile-cache", str(args.compile_cache)] if args.compile_cache else []
    return argv


def run_figure(fig: str, args, root: Path) -> dict:
    """Import and run one figure: its table row (status ok, failed or skipped)."""
    module_name = FIGURES[fig]
    try:
        module = importlib.import_module(module_name)
    except Exception as e:  # e.g. MuJoCo missing for the pendulum
        return {"figure": fig, "status": "skipped", "wall_s": None,
                "result": f"import failed: {type(e).__name__}: {e}"}
    argv = figure_argv(args, root / experiment_of(fig))
    print(f"\n######## {fig}: python -m {module_name} {' '.join(argv)}", flush=True)
    t0 = time.perf_counter()
    try:
        status, text = "ok", headline(fig, module.main(argv) or {})
        if args.quick:
            text = (SMOKE_ZEROS if fig in SMOKE_ONLY else SMOKE_LABEL) + text
    except SystemExit as e:  # argparse errors inside a figure
        status, text = "failed", f"exit {e.code}"
    except Exception as e:
        traceback.print_exc()
        status, text = "failed", f"{type(e).__name__}: {e}"
    return {"figure": fig, "status": status, "wall_s": round(time.perf_counter() - t0, 1),
            "result": text}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.claims:
        print(claims_markdown(args.out_root or records.RESULTS_ROOT))
        return 0
    cli.use_compile_cache(args.compile_cache)
    selected = [f for f in (args.only or FIGURES) if f not in set(args.skip)]
    root = args.out_root or (records.RESULTS_ROOT / "_scratch" if args.quick
                             else records.RESULTS_ROOT)
    if args.jobs > 1:
        with tempfile.TemporaryDirectory(prefix="jpgpe-reproduce-") as scratch:
            table = jobs.run_figures(
                selected, args.jobs, lambda fig, summary: child_argv(fig, args, root, summary),
                lambda fig: root / experiment_of(fig) / "reproduce.log", Path(scratch))
    else:
        table = [run_figure(fig, args, root) for fig in selected]
    print("\n" + "=" * 80)
    columns = ["figure", "status", "wall_s"] + (["process_wall_s"] if args.jobs > 1 else [])
    tables.print_table(table, columns=columns + ["result"],
                       title="reproduce: results" + (" (--quick: smoke tests at tiny sizes, "
                                                     "not the paper's)" if args.quick else ""),
                       wrap={"result": RESULT_WIDTH})
    print(f"outputs under {root}/")
    if args.summary:
        records.write_json(args.summary, {"figures": table, "quick": args.quick,
                                          "meta": records.metadata(None)})
    return 1 if any(row["status"] == "failed" for row in table) else 0


if __name__ == "__main__":
    sys.exit(main())
