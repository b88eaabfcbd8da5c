"""Shared utilities of the experiment scripts: command line, metadata, result files, plots.

Every figure script follows the same shape::

    parser = common.make_parser("fig2_rastrigin_max", __doc__, runs=100, evaluations=200_000)
    args = common.parse_args(parser, argv)          # validates, resolves --out
    meta = common.metadata(args)                    # command line, versions, machine, date
    res = jpgpe.optimize(...)
    summary = common.save_run(args.out, "sys_mpgpe", res, meta, threshold=..., maximize=True)
    common.plot_curves(args.out / "fig2.png", {"SyS-MPGPE": res, ...}, hline=...)
    common.print_table(rows)

and exposes ``main(argv=None) -> dict`` so ``experiments/reproduce.py`` can run it and
collect its summary (``{"rows": [...], "out": str, ...}``).

Files written by :func:`save_run` for a run set called ``name``:

- ``name.npz``  per-run curves (float32): ``evaluations (L,)``, ``best_so_far (R, L)``,
  ``center_reward (R, L)``, ``mean_reward (R, L)``, plus ``best_reward (R,)`` and
  ``num_nonfinite (R,)``. Curves are thinned to at most ``max_points`` log points.
- ``name.csv``  the same curves aggregated over runs (mean, std, min, max per column).
- ``name.json`` summary statistics and the metadata record.

Reaching the optimum is defined once, here (:func:`first_reach`): a run has *reached* a
target at the first log point where its curve is at least the threshold (at most, when
minimising). Callers pass the threshold; the Rastrigin scripts use
``jpgpe.tasks.rastrigin.REACH_FRACTION`` of the way from the worst to the best value.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:  # scripts run as ``python experiments/figX.py``
    sys.path.insert(0, str(REPO_ROOT))
RESULTS_ROOT = REPO_ROOT / "results"

CURVES = ("best_so_far", "center_reward", "mean_reward")

#: values of --shard: ``jpgpe.optimize``'s ``shard`` layouts, "none" for one device
SHARD_CHOICES = ("none", "runs", "pairs")


# --------------------------------------------------------------------------- command line


def positive_int(text: str) -> int:
    """argparse type: an integer > 0 (accepts 2e5, 200_000)."""
    try:
        value = float(str(text).replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if not np.isfinite(value) or value != int(value) or value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return int(value)


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    if str(text).strip() == "0":
        return 0
    return positive_int(text)


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def float_list(text: str) -> list[float]:
    """argparse type: comma-separated positive floats, e.g. ``0.2,0.1``."""
    items = [t for t in str(text).replace(" ", "").split(",") if t]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list of numbers")
    return [positive_float(t) for t in items]


def int_list(text: str) -> list[int]:
    """argparse type: comma-separated positive integers, e.g. ``20,200,2000``."""
    items = [t for t in str(text).replace(" ", "").split(",") if t]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list of integers")
    return [positive_int(t) for t in items]


def make_parser(experiment: str, description: str | None = None, *, runs: int,
                evaluations: int, log_points: int = 200) -> argparse.ArgumentParser:
    """An argument parser with the options every experiment shares.

    Args:
      experiment: the experiment's name; results go to ``results/<experiment>/`` by default.
      description: help text (the script's docstring).
      runs, evaluations, log_points: the paper-size defaults.
    """
    p = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(experiment=experiment)
    p.add_argument("--quick", action="store_true",
                   help="a tiny version (small sizes, few runs) finishing in seconds")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="PRNG seed (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default results/{experiment}/, "
                        f"results/_scratch/{experiment}/ with --quick)")
    p.add_argument("--runs", type=positive_int, default=None,
                   help=f"independent runs per algorithm (default {runs})")
    p.add_argument("--evaluations", type=positive_int, default=None,
                   help=f"fitness evaluations per run (default {evaluations:g})")
    p.add_argument("--log-points", type=positive_int, default=None,
                   help=f"log points per curve (default {log_points})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--shard", choices=SHARD_CHOICES, default="none",
                   help="spread each run set over all local devices (jpgpe.optimize's shard): "
                        "'runs' (whole runs per device; --runs divisible by the device count), "
                        "'pairs' (every update's samples split over the devices, for few runs "
                        "with many pairs) or 'none' (default)")
    p.add_argument("--unroll", type=positive_int, default=1,
                   help="updates per iteration of the compiled loop (jpgpe.optimize's unroll; "
                        "8 is faster on a GPU, same results)")
    p.set_defaults(_defaults=dict(runs=runs, evaluations=evaluations, log_points=log_points))
    return p


def shard_layout(args: argparse.Namespace) -> str | None:
    """``jpgpe.optimize``'s ``shard`` for ``--shard`` (None for "none" or no such option)."""
    value = getattr(args, "shard", "none")
    return None if value == "none" else value


def parse_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None, *,
               defaults: Mapping[str, Any] | None = None,
               quick: Mapping[str, Any] | None = None) -> argparse.Namespace:
    """Parse, fill defaults (the ``quick`` values under --quick), resolve and create --out.

    Options left unset (``None``) on the command line take the paper's default (those given
    to :func:`make_parser` and ``defaults``), or the value in ``quick`` when --quick is
    given; an explicit option always wins.
    """
    args = parser.parse_args(None if argv is None else list(argv))
    defaults = {**args._defaults, **(defaults or {})}
    del args._defaults
    if args.quick and quick:
        defaults.update(quick)
    for key, value in defaults.items():
        if getattr(args, key, None) is None:
            setattr(args, key, value)
    if args.out is None:
        base = RESULTS_ROOT / "_scratch" if args.quick else RESULTS_ROOT
        args.out = base / args.experiment
    args.out = Path(args.out)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} exists and is not a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    return args


# --------------------------------------------------------------------------- metadata


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or platform.processor())."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO_ROOT,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def source_digest(package: str = "jpgpe") -> str | None:
    """SHA-1 (12 hex digits) of the package's Python sources: identifies the core version
    that made a result, also where there is no git checkout (e.g. a copied working tree)."""
    import hashlib

    root = REPO_ROOT / package
    files = sorted(root.rglob("*.py"))
    if not files:
        return None
    h = hashlib.sha1()
    for f in files:
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _git_dirty(paths: Sequence[str] = ("jpgpe",)) -> list[str] | None:
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--", *paths], cwd=REPO_ROOT,
                             capture_output=True, text=True, timeout=5)
        if out.returncode != 0:
            return None
        return [line[3:] for line in out.stdout.splitlines() if line.strip()]
    except (OSError, subprocess.SubprocessError):
        return None


def metadata(args: argparse.Namespace | None = None, **extra: Any) -> dict[str, Any]:
    """A record of how a result was made: command, seed, versions, machine, date."""
    import jax

    try:
        import jpgpe
        jpgpe_version = getattr(jpgpe, "__version__", "unknown")
    except Exception:  # the core library may be absent when only plotting
        jpgpe_version = None
    devices = jax.devices()
    argv = getattr(args, "argv", sys.argv[1:])
    script = getattr(args, "experiment", Path(sys.argv[0]).stem)
    meta = {
        "command": "python -m experiments." + script + (" " + shlex.join(argv) if argv else ""),
        "seed": getattr(args, "seed", None),
        "quick": getattr(args, "quick", None),
        "versions": {"python": platform.python_version(), "jax": jax.__version__,
                     "jpgpe": jpgpe_version, "numpy": np.__version__},
        "machine": {"cpu": cpu_model(), "cpu_count": os.cpu_count(),
                    "jax_backend": jax.default_backend(),
                    "device": devices[0].device_kind if devices else None,
                    "num_devices": len(devices), "platform": platform.platform()},
        "git_commit": _git_commit() or os.environ.get("JPGPE_GIT_COMMIT"),
        "jpgpe_uncommitted": _git_dirty(),
        "jpgpe_source_sha1": source_digest(),
        "date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "started_unix": round(time.time(), 3),
    }
    if args is not None:
        meta["args"] = {k: (str(v) if isinstance(v, Path) else v)
                        for k, v in vars(args).items() if k not in ("argv",)}
    meta.update(extra)
    return meta


# --------------------------------------------------------------------------- results


def curves_of(result: Any) -> dict[str, np.ndarray]:
    """The logged curves of an ``OptimizeResult`` (or a dict with the same keys) as numpy."""
    get = (lambda k: result[k]) if isinstance(result, Mapping) else (lambda k: getattr(result, k))
    out = {"evaluations": np.asarray(get("evaluations"))}
    for key in CURVES + ("best_reward", "num_nonfinite"):
        try:
            out[key] = np.asarray(get(key))
        except (KeyError, AttributeError):
            pass
    return out


def select_runs(result: Any, index: Any) -> dict[str, np.ndarray]:
    """The curves of a subset of runs (index: slice, bool mask or integer array)."""
    c = curves_of(result)
    return {k: (v if k == "evaluations" else v[index]) for k, v in c.items()}


def thin(curves: Mapping[str, np.ndarray], max_points: int) -> dict[str, np.ndarray]:
    """Keep at most ``max_points`` log points (always the last one)."""
    n = len(curves["evaluations"])
    if n <= max_points:
        return dict(curves)
    idx = np.unique(np.round(np.linspace(0, n - 1, max_points)).astype(int))
    return {k: (v[..., idx] if k == "evaluations" or k in CURVES else v)
            for k, v in curves.items()}


def first_reach(evaluations: np.ndarray, curve: np.ndarray, threshold: float,
                maximize: bool = True) -> np.ndarray:
    """Evaluations at which each run first reaches ``threshold`` (NaN if never).

    Args:
      evaluations: (L,) evaluations at each log point.
      curve: (R, L) a per-run curve (e.g. best_so_far).
      threshold: the target value, in the curve's units.
      maximize: reached means ``curve >= threshold`` (``<=`` when False).
    """
    curve = np.atleast_2d(curve)
    hit = curve >= threshold if maximize else curve <= threshold
    any_hit = hit.any(axis=1)
    first = np.argmax(hit, axis=1)
    return np.where(any_hit, np.asarray(evaluations, float)[first], np.nan)


def stats(values: np.ndarray) -> dict[str, float | None]:
    """mean/std/min/max/median of the finite entries (None when there are none)."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "median": None, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
            "max": float(v.max()), "median": float(np.median(v)), "n": int(v.size)}


def summarize(curves: Mapping[str, np.ndarray], *, threshold: float | None = None,
              maximize: bool = True) -> dict[str, Any]:
    """Summary statistics of a run set: final values and, given a threshold, reaching it."""
    s: dict[str, Any] = {"runs": int(curves["best_so_far"].shape[0]),
                         "evaluations_per_run": float(curves["evaluations"][-1]),
                         "maximize": bool(maximize)}
    for key in CURVES:
        if key in curves:
            s[f"final_{key}"] = stats(curves[key][:, -1])
    if "num_nonfinite" in curves:
        s["num_nonfinite_total"] = int(np.sum(curves["num_nonfinite"]))
    if threshold is not None:
        s["threshold"] = float(threshold)
        for key in ("best_so_far", "center_reward"):
            if key in curves:
                reach = first_reach(curves["evaluations"], curves[key], threshold, maximize)
                s[f"reach_{key}"] = {"reached": int(np.isfinite(reach).sum()),
                                     "runs": int(reach.size), "evaluations": stats(reach)}
    return s


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def write_json(path: Path | str, obj: Any) -> None:
    """Write ``obj`` as indented JSON (numpy scalars/arrays converted)."""
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, default=_json_default, allow_nan=False)
        f.write("\n")


def save_run(out_dir: Path | str, name: str, result: Any, meta: Mapping[str, Any], *,
             threshold: float | None = None, maximize: bool = True, max_points: int = 300,
             extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Write one run set's curves (NPZ per run, CSV over runs) and summary JSON.

    Args:
      out_dir: the experiment's output folder.
      name: the run set's file stem (e.g. ``"sys_mpgpe"``).
      result: a ``jpgpe.OptimizeResult`` or a dict of its curves (see :func:`select_runs`).
      meta: the :func:`metadata` record, stored in the JSON.
      threshold, maximize: the target value for the "reached" statistics.
      max_points: stored curves are thinned to at most this many log points (the summary
        statistics, e.g. evaluations to reach the threshold, use all of them).
      extra: more fields for the summary (hyperparameters, labels, ...).
    Returns:
      The summary dict (without ``meta``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    full = curves_of(result)
    c = thin(full, max_points)  # stored curves; the statistics use every log point
    np.savez_compressed(out_dir / f"{name}.npz",
                        **{k: (v.astype(np.float32) if v.dtype.kind == "f" else v)
                           for k, v in c.items()})
    cols, data = ["evaluations"], [c["evaluations"].astype(float)]
    for key in CURVES:
        if key in c:
            v = c[key].astype(float)
            for agg, fn in (("mean", np.mean), ("std", np.std), ("min", np.min), ("max", np.max)):
                cols.append(f"{key}_{agg}")
                data.append(fn(v, axis=0))
    np.savetxt(out_dir / f"{name}.csv", np.stack(data, axis=1), delimiter=",",
               header=",".join(cols), comments="", fmt="%.7g")
    summary = summarize(full, threshold=threshold, maximize=maximize)
    summary["name"] = name
    summary["stored_log_points"] = int(len(c["evaluations"]))
    if extra:
        summary.update(extra)
    write_json(out_dir / f"{name}.json", {**summary, "meta": dict(meta)})
    return summary


def run_and_save(args: argparse.Namespace, name: str, strategy: Any, fitness_fn: Any, *,
                 key: Any, meta: Mapping[str, Any], maximize: bool = True,
                 threshold: float | None = None, hyperparams: Any = None,
                 runs: int | None = None, evaluations: int | None = None,
                 extra: Mapping[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    """Run ``jpgpe.optimize`` once (all runs vmapped) and :func:`save_run` its curves.

    ``runs``/``evaluations`` default to ``args.runs``/``args.evaluations``; ``args.shard``
    (``--shard``) chooses the device layout. The summary gets
    the strategy's description, its population size and the wall-clock time (compilation
    included). Returns ``(result, summary)``.
    """
    import jax
    import jpgpe

    runs = args.runs if runs is None else runs
    evaluations = args.evaluations if evaluations is None else evaluations
    if evaluations < strategy.population_size:
        print(f"{args.experiment}: error: --evaluations {evaluations} is less than one update "
              f"of {name} ({strategy.population_size} evaluations)", file=sys.stderr)
        raise SystemExit(2)
    if progress_enabled(args):
        print(f"[{args.experiment}] {name}: {strategy!r}, {runs} runs x {evaluations:g} "
              f"evaluations", flush=True)
    t0 = time.perf_counter()
    res = jpgpe.optimize(strategy, fitness_fn, key, num_evaluations=evaluations,
                         num_runs=runs, maximize=maximize, hyperparams=hyperparams,
                         num_log_points=args.log_points, progress=progress_enabled(args),
                         shard=shard_layout(args), unroll=getattr(args, "unroll", 1))
    jax.block_until_ready(res.best_reward)
    wall = time.perf_counter() - t0
    total = float(np.asarray(res.evaluations)[-1]) * runs
    info = {"strategy": repr(strategy), "population_size": int(strategy.population_size),
            "wall_s": round(wall, 3), "evaluations_per_s": total / max(wall, 1e-9)}
    info.update(extra or {})
    summary = save_run(args.out, name, res, meta, threshold=threshold, maximize=maximize,
                       extra=info)
    return res, summary


def elapsed(meta: Mapping[str, Any]) -> float | None:
    """Seconds since :func:`metadata` made ``meta`` (the experiment's wall-clock so far)."""
    t = meta.get("started_unix")
    return None if t is None else round(time.time() - t, 1)


def load_run(out_dir: Path | str, name: str) -> dict[str, Any]:
    """Read back what :func:`save_run` wrote: curves (dict of arrays) and summary."""
    out_dir = Path(out_dir)
    with np.load(out_dir / f"{name}.npz") as z:
        curves = {k: z[k] for k in z.files}
    with open(out_dir / f"{name}.json") as f:
        summary = json.load(f)
    return {"curves": curves, "summary": summary}


# --------------------------------------------------------------------------- plots & tables


CURVE_TITLES = {"best_so_far": "best sample so far", "center_reward": "search centre",
                "mean_reward": "mean sample reward"}


def plot_curves(path: Path | str, runs: Mapping[str, Any], *,
                keys: str | Sequence[str] = ("mean_reward", "center_reward", "best_so_far"),
                title: str = "", ylabel: str = "reward", hline: float | None = None,
                hline_label: str = "optimum", logy: bool = False, minmax: bool = True,
                legend_loc: str = "best") -> Path:
    """Paper-style plot: per label the mean curve, a ± std band and dashed min/max over runs.

    Args:
      path: PNG file to write.
      runs: label -> OptimizeResult or curves dict (each with ``evaluations`` and the keys).
      keys: the curve(s) to plot, one panel each (best_so_far, center_reward, mean_reward).
      hline: draw a horizontal reference line (e.g. the known optimum).
      logy: symmetric-log y axis (minimisation plots).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = (keys,) if isinstance(keys, str) else tuple(keys)
    fig, axes = plt.subplots(1, len(keys), figsize=(5.6 * len(keys), 4.3), dpi=100,
                             squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, key in zip(axes[0], keys):
        for i, (label, res) in enumerate(runs.items()):
            c = curves_of(res)
            x = c["evaluations"].astype(float)
            y = np.atleast_2d(c[key]).astype(float)
            color = colors[i % len(colors)]
            mean, std = y.mean(0), y.std(0)
            ax.plot(x, mean, color=color, lw=1.6, label=f"{label} (n={y.shape[0]})")
            ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2, lw=0)
            if minmax and y.shape[0] > 1:
                ax.plot(x, y.min(0), color=color, lw=0.7, ls="--")
                ax.plot(x, y.max(0), color=color, lw=0.7, ls="--")
        if hline is not None:
            ax.axhline(hline, color="k", lw=0.8, ls=":", label=hline_label)
        if logy:
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("evaluations")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title} — {CURVE_TITLES.get(key, key)}" if title else
                     CURVE_TITLES.get(key, key), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc=legend_loc, fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not np.isfinite(v):
            return "-"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.3e}"
    return str(v)


def format_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    """A plain-text table of dict rows (columns: the union of keys, in first-seen order)."""
    if not rows:
        return "(no rows)"
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    cells = [[_fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join([line, sep, *body])


def print_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
                title: str | None = None) -> None:
    """Print :func:`format_table` (with an optional title line)."""
    if title:
        print(f"\n== {title}")
    print(format_table(rows, columns), flush=True)


def summary_row(label: str, summary: Mapping[str, Any], *, scale: float | None = None) -> dict:
    """One table row from a :func:`save_run` summary (``scale``: divide rewards by it)."""
    def val(stat_key: str, field: str = "mean") -> float | None:
        st = summary.get(stat_key) or {}
        v = st.get(field)
        return None if v is None else (v / scale if scale else v)

    row = {"algorithm": label, "runs": summary.get("runs"),
           "final_best": val("final_best_so_far"), "final_best_std": val("final_best_so_far", "std"),
           "final_center": val("final_center_reward")}
    reach = summary.get("reach_best_so_far")
    if reach:
        ev = reach["evaluations"]
        row.update(reached=f"{reach['reached']}/{reach['runs']}", reach_mean=ev["mean"],
                   reach_min=ev["min"], reach_max=ev["max"])
    return row


def progress_enabled(args: argparse.Namespace) -> bool:
    """Whether to show progress bars (off with --no-progress)."""
    return not getattr(args, "no_progress", False)
