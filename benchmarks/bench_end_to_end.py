"""End to end: wall-clock of the whole paper reproduction (experiments.reproduce), per figure.

    python -m benchmarks.bench_end_to_end --quick                  # tiny sizes (minutes on 2 cores)
    python -m benchmarks.bench_end_to_end                          # paper sizes (GPU; hours on a CPU)
    python -m benchmarks.bench_end_to_end --only fig2,fig3,fig4    # a first part ...
    python -m benchmarks.bench_end_to_end --resume                 # ... then the rest, same JSON

Every figure runs through :mod:`experiments.reproduce` itself (``reproduce.main(["--only",
fig, ...])``), one after another in this process, so the figures share one JAX start-up as
in ``python -m experiments.reproduce``. ``--isolate`` runs each figure in its own ``python
-m experiments.reproduce --only <fig>`` process instead (then a figure's time includes the
interpreter and JAX start-up, and ``--timeout`` bounds it). The figures' files go to a fresh
temporary folder, removed at the end (``--out-root DIR`` keeps them there); the committed
``results/`` are never written.

Timed, in seconds: the import of jax, jpgpe and experiments.reproduce (``import_s``), JAX's
backend start (``backend_init_s``) and a first trivial jit compile (``first_compile_s``);
then per figure the import of its module (``import_s``) and its reproduce call (``wall_s``;
``reproduce_wall_s`` is reproduce's own figure time, which leaves the import out); and
the totals. Compilation inside a figure is part of its ``wall_s``; in-process figures also
record ``compile`` (JAX's own tracing, lowering and XLA compile seconds and the number of
XLA compiles during the figure, from :class:`benchmarks.common.CompileClock`). The 1-minute load
average before and after each figure is recorded too: on a shared machine, other work
slows every figure.

The JSON (``benchmarks/results/end_to_end-<backend>.json``, with --quick
``end_to_end_quick-<backend>.json``, or ``--out``) holds the machine and versions, every
figure's seconds, status and exit status, the totals and the exact commands. It is
rewritten (atomically) after every figure, so a run stopped by a time limit keeps the
figures done so far. ``--resume`` runs only the figures that are not yet ``ok`` in that JSON
and adds them to it (``--skip-done FILE`` takes the finished figures from another file);
every figure records the invocation it came from, and every invocation its command, start
time and machine. ``--stop-after S`` starts no new figure once S seconds have passed, so an
invocation ends cleanly inside a time limit and ``--resume`` picks up the rest.
"""
from __future__ import annotations

import time

T_START = time.perf_counter()  # before the imports, so import_s covers them

import argparse  # noqa: E402
import datetime as _dt  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from tools import reporting  # noqa: E402

from benchmarks import common  # noqa: E402

NAME = "end_to_end"
#: how a figure is run: ``python -m <REPRODUCE> --only <fig> ...``
REPRODUCE = "experiments.reproduce"
#: options that must match between invocations merged into one JSON
SAME_SIZE = ("quick", "seed", "runs")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _load() -> float | None:
    """The 1-minute load average (other work on a shared machine slows every figure)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):  # not Unix
        return None


#: compile-time accounting of the in-process figures (set by :func:`startup`)
CLOCK: common.CompileClock | None = None


def startup() -> dict:
    """Seconds to import jax + jpgpe + experiments.reproduce, start the backend, compile once."""
    t0 = time.perf_counter()
    import jax
    import jax.numpy as jnp

    import jpgpe  # noqa: F401
    from experiments import reproduce  # noqa: F401
    global CLOCK
    CLOCK = common.CompileClock()
    t1 = time.perf_counter()
    jax.devices()
    t2 = time.perf_counter()
    jax.block_until_ready(jax.jit(lambda x: x + 1)(jnp.float32(1)))
    t3 = time.perf_counter()
    return {"before_imports_s": round(t0 - T_START, 3), "import_s": round(t1 - t0, 3),
            "backend_init_s": round(t2 - t1, 3), "first_compile_s": round(t3 - t2, 3)}


def parse(argv):
    from experiments import reproduce

    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="the reproduction's --quick (tiny sizes, not the paper's)")
    p.add_argument("--only", default=None,
                   help="comma-separated figures (default all: " + ",".join(reproduce.FIGURES) + ")")
    p.add_argument("--skip", default="", help="comma-separated figures to leave out")
    p.add_argument("--seed", type=int, default=0, help="the reproduction's --seed")
    p.add_argument("--runs", type=int, default=None, help="the reproduction's --runs")
    p.add_argument("--out-root", type=Path, default=None,
                   help="keep the figures' files here (default: a temporary folder, removed)")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default benchmarks/results/end_to_end-<backend>.json,"
                        " end_to_end_quick-<backend>.json with --quick; a folder puts that name in it)")
    p.add_argument("--resume", action="store_true",
                   help="continue the JSON of --out: run only the figures not yet ok in it")
    p.add_argument("--skip-done", type=Path, default=None, metavar="FILE",
                   help="like --resume, but take the finished figures from FILE")
    p.add_argument("--stop-after", type=float, default=None, metavar="S",
                   help="start no new figure once S seconds have passed (then --resume)")
    p.add_argument("--compile-cache", type=Path, default=None, metavar="DIR",
                   help="the reproduction's --compile-cache (a second run with the same DIR "
                        "measures the reproduction with its programs already compiled)")
    p.add_argument("--isolate", action="store_true",
                   help=f"each figure in its own `python -m {REPRODUCE}` process")
    p.add_argument("--timeout", type=float, default=None,
                   help="with --isolate: seconds per figure before it is killed")
    args = p.parse_args(argv)

    def figs(text):
        items = [t.strip().lower() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in reproduce.FIGURES]
        if bad:
            p.error(f"unknown figure(s) {bad}; choose from {', '.join(reproduce.FIGURES)}")
        return items

    chosen = figs(args.only) if args.only else list(reproduce.FIGURES)
    args.figures = [f for f in chosen if f not in set(figs(args.skip))]
    if args.timeout is not None and not args.isolate:
        p.error("--timeout needs --isolate (an in-process figure cannot be stopped)")
    if args.resume and args.skip_done:
        p.error("give --resume or --skip-done FILE, not both")
    return p, args


def load_previous(p, path: Path | None, args) -> dict | None:
    """The JSON an invocation continues, checked to be of the same sizes."""
    if path is None:
        return None
    if not path.exists():
        if args.resume:
            print(f"# --resume: {path} does not exist yet, starting afresh", flush=True)
            return None
        p.error(f"--skip-done: no file {path}")
    doc = json.loads(path.read_text())
    if doc.get("benchmark") != NAME:
        p.error(f"{path} is not an {NAME} result (benchmark={doc.get('benchmark')!r})")
    mine = {k: getattr(args, k) for k in SAME_SIZE}
    theirs = {k: doc.get("config", {}).get(k) for k in SAME_SIZE}
    if mine != theirs:
        p.error(f"{path} was made with {theirs}, this run is {mine}: not the same reproduction")
    return doc


def reproduce_argv(fig: str, args, root: Path, summary: Path) -> list[str]:
    argv = ["--only", fig, "--out-root", str(root), "--summary", str(summary),
            "--seed", str(args.seed), "--no-progress"]
    argv += ["--quick"] if args.quick else []
    argv += ["--runs", str(args.runs)] if args.runs else []
    argv += ["--compile-cache", str(args.compile_cache)] if args.compile_cache else []
    return argv


def run_figure(fig: str, args, root: Path, work: Path) -> dict:
    """One figure through experiments.reproduce: seconds, status, exit status, headline."""
    from experiments import reproduce

    summary = work / f"{fig}.json"
    argv = reproduce_argv(fig, args, root, summary)
    row = {"figure": fig, "module": reproduce.FIGURES.get(fig), "started_utc": _now(),
           "isolated": args.isolate,
           "command": shlex.join(["python", "-m", REPRODUCE, *argv])}
    if not args.isolate and row["module"]:
        t0 = time.perf_counter()
        try:  # import first, timed apart; reproduce.main then finds it imported
            importlib.import_module(row["module"])
        except Exception:  # noqa: BLE001 - reproduce.main reports it as skipped
            pass
        row["import_s"] = round(time.perf_counter() - t0, 3)
    row["loadavg_1m_before"] = _load()
    before = CLOCK.snapshot() if CLOCK else None
    t0 = time.perf_counter()
    status = None
    if args.isolate:
        try:
            rc = subprocess.run([sys.executable, "-m", REPRODUCE, *argv], cwd=common.ROOT,
                                timeout=args.timeout).returncode
        except subprocess.TimeoutExpired:
            rc, status = None, "timeout"
    else:
        try:
            rc = reproduce.main(argv)
        except Exception as e:  # noqa: BLE001 - reproduce catches a figure's own errors
            rc, status = None, f"crashed: {type(e).__name__}: {e}"
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    if before is not None and not args.isolate:
        row["compile"] = common.CompileClock.since(before, CLOCK.snapshot())
    row["loadavg_1m_after"] = _load()
    row["exit_status"] = rc
    table = json.loads(summary.read_text())["figures"] if summary.exists() else []
    if table:
        status = status or table[0]["status"]
        row["reproduce_wall_s"] = table[0]["wall_s"]
        row["result"] = table[0]["result"]
    row["status"] = status or ("crashed" if rc else "no summary")
    return row


def document(previous: dict | None, invocation: dict, rows: list[dict], args) -> dict:
    """The JSON payload: previous figures kept unless rerun now, every invocation listed."""
    from experiments import reproduce

    figures = {r["figure"]: r for r in (previous or {}).get("figures", [])}
    figures.update({r["figure"]: r for r in rows})
    ordered = [figures[f] for f in reproduce.FIGURES if f in figures]
    invocations = [i for i in (previous or {}).get("invocations", [])
                   if i["index"] != invocation["index"]] + [invocation]
    fig_s = sum(r["wall_s"] for r in ordered)
    startup_s = sum(sum(v for k, v in i["startup"].items() if k.endswith("_s"))
                    for i in invocations)
    ok = [r["figure"] for r in ordered if r["status"] == "ok"]
    return {
        "config": {k: getattr(args, k) for k in SAME_SIZE},
        "command": invocation["command"],
        "figures": ordered,
        "total_s": round(fig_s, 3),
        "total_with_startup_s": round(fig_s + startup_s, 3),
        "figures_ok": ok,
        "not_ok": [f for f in reproduce.FIGURES if f not in ok],
        "complete": len(ok) == len(reproduce.FIGURES),
        "mixed_machines": len({json.dumps(i["machine"]["devices"]) for i in invocations}) > 1,
        "invocations": invocations,
    }


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    start = startup()  # first: parse() imports experiments.reproduce
    p, args = parse(argv)
    path = common.output_path(NAME + ("_quick" if args.quick else ""), args.out)
    previous = load_previous(p, path if args.resume else args.skip_done, args)
    done = {r["figure"] for r in (previous or {}).get("figures", []) if r["status"] == "ok"}
    todo = [f for f in args.figures if f not in done]
    index = 1 + max([i["index"] for i in (previous or {}).get("invocations", [])], default=0)
    invocation = {"index": index, "started_utc": _now(),
                  "command": shlex.join(["python", "-m", "benchmarks.bench_end_to_end", *argv]),
                  "figures_requested": args.figures, "figures_run": [], "startup": start,
                  "machine": common.machine_info(), "finished": False}
    print("#", common.describe_machine(invocation["machine"]), flush=True)
    print(f"# startup: import {start['import_s']:.2f} s, backend {start['backend_init_s']:.2f} s,"
          f" first compile {start['first_compile_s']:.2f} s; invocation {index}", flush=True)
    if done & set(args.figures):
        print(f"# already done (from {path if args.resume else args.skip_done}): "
              f"{', '.join(f for f in args.figures if f in done)}", flush=True)

    work = Path(tempfile.mkdtemp(prefix="jpgpe-e2e-"))
    root = args.out_root or work / "results"
    rows, failed = [], False

    def save():
        invocation["wall_s"] = round(time.perf_counter() - T_START, 3)
        common.write_json(NAME, document(previous, invocation, rows, args), path)

    try:
        save()
        for n, fig in enumerate(todo, 1):
            elapsed = time.perf_counter() - T_START
            if args.stop_after is not None and elapsed >= args.stop_after:
                invocation["stopped_before"] = fig
                print(f"[end_to_end] --stop-after {args.stop_after:g}: {elapsed:.0f} s passed, "
                      f"not starting {', '.join(todo[n - 1:])} (continue with --resume)", flush=True)
                break
            print(f"[end_to_end] ({n}/{len(todo)}) {fig} ...", flush=True)
            row = run_figure(fig, args, root, work)
            row["invocation"] = index
            rows.append(row)
            invocation["figures_run"].append(fig)
            failed |= row["status"] not in ("ok", "skipped")
            save()
            print(f"[end_to_end] ({n}/{len(todo)}) {fig} {row['status']} in {row['wall_s']:.1f} s "
                  f"(invocation so far {time.perf_counter() - T_START:.1f} s) -> {path}", flush=True)
        invocation["finished"] = True
        save()
    finally:
        shutil.rmtree(work, ignore_errors=True)

    doc = json.loads(path.read_text())
    print()
    reporting.print_table(doc["figures"], ["figure", "status", "exit_status", "import_s", "wall_s",
                                           "reproduce_wall_s", "loadavg_1m_before", "invocation"],
                          title="end to end: " + ("--quick sizes" if args.quick else "paper sizes"),
                          align="right")
    print(f"total {doc['total_s']:.1f} s over the figures, {doc['total_with_startup_s']:.1f} s "
          f"with the start-up of {len(doc['invocations'])} invocation(s); "
          + ("complete" if doc["complete"] else f"not ok: {', '.join(doc['not_ok'])}")
          + (" (MIXED MACHINES)" if doc["mixed_machines"] else ""))
    print(f"wrote {path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
