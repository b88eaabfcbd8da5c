"""Meta-parameter sweeps of PGPE, MPGPE and SyS-MPGPE on the Rastrigin function.

The grid is the product of every option that takes a comma-separated list::

    python -m experiments.sweep --algorithms SysMPGPE,PGPE --lr-mu 0.05,0.2 \\
        --dims 20,200 --seeds 0,1,2 --runs 10 --evaluations 20000 \\
        --task rastrigin-max --out results/_scratch/sweep
    python -m experiments.sweep --config experiments/sweep_configs/quick.json
    python -m experiments.sweep ... --resume        # continue an interrupted sweep
    python -m experiments.sweep --quick             # a tiny sweep, seconds

Grouping. Settings that share array shapes (same algorithm and dimension) form one *group*
and run as ONE ``jpgpe.optimize`` call: the step sizes (α_μ, α_σ, α_π) x seeds x runs are
laid out along the vmapped run axis as per-run hyperparameters, so a group compiles once however many settings it holds. The run axis is
ordered (setting, seed, run), run index ``(i * num_seeds + j) * runs + r``. Every run has its
own PRNG key: the group key is derived from ``--seed``, the group's name and the list of
``--seeds``, and ``optimize`` splits it into one independent key per run, so the runs of
different seeds (and settings) never share random numbers.

Learning rates. ``--lr-sigma`` and ``--lr-pi`` default to *tied* values, α_σ = α_μ and
α_π = α_μ / 2, the ratio the paper uses in every figure; give them explicitly to sweep
them independently. PGPE has no α_π (its rows show ``-``).

Files in ``--out``:

- ``sweep_config.json``: the resolved sweep (usable as ``--config``).
- ``groups/<group>.npz`` / ``.json``: all runs of a group (full curves, per-run
  hyperparameters and seeds) and the group's specification; a group whose files exist is
  finished and skipped by ``--resume``.
- ``checkpoints/<group>.ckpt.npz``: written every ``--checkpoint-every`` log points while a
  group runs; ``--resume`` continues from it (bit-identical to an uninterrupted sweep).
  A checkpoint that is corrupt or belongs to other settings stops the sweep with an error.
- ``settings/<setting>.{npz,csv,json}``: per setting (all its seeds x runs), the files of
  ``experiments.lib.runs.save_run``.
- ``summary.csv`` / ``summary.json``: one row per setting; ``sweep.png``: quality curves.

Quality is ``jpgpe.tasks.rastrigin.fraction_of_optimum`` (1 = the global optimum of the
task's goal, 0 = the opposite one), so every dimension shares one scale; a run *reached*
the optimum when its best sample's quality is at least ``REACH_FRACTION`` (0.999).
"""
from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import shutil
import sys
import time
import zlib
from pathlib import Path

import numpy as np

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records, tables
from experiments.lib.runs import save_run

EXPERIMENT = "sweep"
#: the algorithms with learning rates to sweep (canonical names, jpgpe.presets)
ALGORITHMS = ("SysMPGPE", "PGPE", "MPGPE")
TASKS = ("rastrigin-max", "rastrigin-min")
# meta-parameters each algorithm uses (PGPE has no mixture weights, hence no α_π)
SWEPT = {"SysMPGPE": ("lr_mu", "lr_sigma", "lr_pi"),
         "MPGPE": ("lr_mu", "lr_sigma", "lr_pi"),
         "PGPE": ("lr_mu", "lr_sigma")}
HP_NAMES = ("lr_mu", "lr_sigma", "lr_pi")
DEFAULTS = dict(algorithms="SysMPGPE,PGPE", lr_mu=f"{paper.STANDARD_RATES['lr_mu']:g}",
                lr_sigma=None, lr_pi=None, dims="20", seeds="0",
                task="rastrigin-max", components=paper.NUM_COMPONENTS, pairs=1,
                checkpoint_every=10)
QUICK = dict(runs=2, evaluations=2000, log_points=20, dims="10", seeds="0,1",
             lr_mu="0.05,0.2")
# keys a --config file may hold (dashes or underscores), and the parser's dest they set
CONFIG_KEYS = ("algorithms", "lr_mu", "lr_sigma", "lr_pi", "dims", "seeds", "runs", "evaluations", "log_points", "task", "seed", "components", "pairs",
               "checkpoint_every")
CURVE_KEYS = ("best_so_far", "center_reward", "mean_reward")


class SweepError(Exception):
    """A problem with the sweep's input or its files: printed as ``error: ...``, exit 2."""


# --------------------------------------------------------------------------- parsing


def _items(value, what):
    """A list of strings from ``"a,b"`` or a JSON list."""
    if isinstance(value, (list, tuple)):
        items = [str(v).strip() for v in value]
    else:
        items = [t.strip() for t in str(value).split(",")]
    items = [t for t in items if t]
    if not items:
        raise SweepError(f"{what}: expected a comma-separated list, got {value!r}")
    return items


def _unique(values, what):
    seen = []
    for v in values:
        if v in seen:
            raise SweepError(f"{what}: {v!r} is given twice")
        seen.append(v)
    return seen


def _numbers(value, what):
    """Positive finite numbers (step sizes) from a list."""
    out = []
    for t in _items(value, what):
        try:
            x = float(t)
        except ValueError:
            raise SweepError(f"{what}: {t!r} is not a number") from None
        if not math.isfinite(x) or x <= 0:
            raise SweepError(f"{what}: {t!r} is out of range, allowed (0, inf)")
        out.append(x)
    return _unique(out, what)


def _ints(value, what, *, minimum):
    out = []
    for t in _items(value, what):
        try:
            x = float(t.replace("_", ""))
        except ValueError:
            raise SweepError(f"{what}: {t!r} is not an integer") from None
        if not math.isfinite(x) or x != int(x) or x < minimum:
            raise SweepError(f"{what}: {t!r} must be an integer >= {minimum}")
        out.append(int(x))
    return _unique(out, what)


def _one_int(value, what, *, minimum):
    if isinstance(value, (list, tuple)) or "," in str(value):
        raise SweepError(f"{what}: expected one integer, got {value!r}")
    return _ints(value, what, minimum=minimum)[0]


def _algorithms(value):
    out = []
    for t in _items(value, "--algorithms"):
        try:
            name = presets.algorithm_name(t)
        except ValueError:
            name = None
        if name not in ALGORITHMS:
            hint = (" (the ES has no learning rates to sweep: see "
                    "experiments.figures.fig3_rastrigin_min)" if name == "ES" else "")
            raise SweepError(f"--algorithms: unknown {t!r}; choose from "
                             f"{', '.join(ALGORITHMS)}{hint}")
        out.append(name)
    return _unique(out, "--algorithms")


def build_parser() -> argparse.ArgumentParser:
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=10, evaluations=20_000)
    lists = p.add_argument_group("the grid (comma-separated lists)")
    lists.add_argument("--algorithms", default=None,
                       help=f"any of {','.join(ALGORITHMS)} (default {DEFAULTS['algorithms']})")
    lists.add_argument("--lr-mu", default=None, metavar="LIST",
                       help=f"alpha_mu values (default {DEFAULTS['lr_mu']})")
    lists.add_argument("--lr-sigma", default=None, metavar="LIST",
                       help="alpha_sigma values (default: tied, alpha_sigma = alpha_mu)")
    lists.add_argument("--lr-pi", default=None, metavar="LIST",
                       help="alpha_pi values of the mixtures (default: tied, "
                            "alpha_pi = alpha_mu / 2)")
    lists.add_argument("--dims", default=None, metavar="LIST",
                       help=f"Rastrigin dimensions (default {DEFAULTS['dims']}; "
                            f"{QUICK['dims']} with --quick)")
    lists.add_argument("--seeds", default=None, metavar="LIST",
                       help=f"seed labels; each seed adds --runs runs per setting "
                            f"(default {DEFAULTS['seeds']}; {QUICK['seeds']} with --quick)")
    p.add_argument("--task", default=None, help=f"{' or '.join(TASKS)} (default "
                                                f"{DEFAULTS['task']})")
    p.add_argument("--components", default=None,
                   help=f"Gaussians per parameter of the mixtures (default "
                        f"{DEFAULTS['components']})")
    p.add_argument("--pairs", default=None,
                   help="symmetric pairs (SysMPGPE, PGPE) or samples (MPGPE) per update "
                        f"(default {DEFAULTS['pairs']}, the paper's protocol)")
    p.add_argument("--config", type=Path, default=None,
                   help="JSON file with any of the keys " + ", ".join(CONFIG_KEYS) +
                        " (lists as JSON lists or comma-separated strings); options given "
                        "on the command line override it")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out: skip finished groups, resume the "
                        "interrupted one from its checkpoint")
    p.add_argument("--overwrite", action="store_true",
                   help="delete the sweep files already in --out and start afresh")
    p.add_argument("--checkpoint-every", default=None, metavar="N",
                   help=f"checkpoint every N log points (default "
                        f"{DEFAULTS['checkpoint_every']})")
    return p


def _load_config(path: Path) -> dict:
    try:
        raw = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SweepError(f"--config: no such file {str(path)!r}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise SweepError(f"--config {str(path)!r} is not a readable JSON file: {err}") from None
    if not isinstance(raw, dict):
        raise SweepError(f"--config {str(path)!r} must hold a JSON object of options")
    out = {}
    for key, value in raw.items():
        dest = str(key).lstrip("-").replace("-", "_")
        if dest not in CONFIG_KEYS:
            raise SweepError(f"--config {str(path)!r}: unknown key {key!r}; allowed: "
                             f"{', '.join(CONFIG_KEYS)}")
        out[dest] = value
    return out


def resolve(argv=None):
    """Parse the command line (and --config) into ``(args, spec)``; ``spec`` is JSON-able.

    Precedence: options on the command line, then the --config file, then the --quick
    sizes, then the defaults.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    parser.set_defaults(seed=None)  # so a config file's seed is not hidden by the default 0
    raw = parser.parse_args(argv)
    given = {k for k, v in vars(raw).items() if v is not None}
    config = _load_config(raw.config) if raw.config is not None else {}
    fill = {**DEFAULTS, "seed": 0, **(QUICK if raw.quick else {}),
            **{k: v for k, v in config.items() if k not in given}}
    args = cli.parse_args(parser, argv, defaults=fill)
    spec = {
        "task": _task(args.task),
        "algorithms": _algorithms(args.algorithms),
        "lr_mu": _numbers(args.lr_mu, "--lr-mu"),
        "lr_sigma": None if args.lr_sigma is None else _numbers(args.lr_sigma, "--lr-sigma"),
        "lr_pi": None if args.lr_pi is None else _numbers(args.lr_pi, "--lr-pi"),
        "dims": _ints(args.dims, "--dims", minimum=1),
        "seeds": _ints(args.seeds, "--seeds", minimum=0),
        "runs": _one_int(args.runs, "--runs", minimum=1),
        "evaluations": _one_int(args.evaluations, "--evaluations", minimum=1),
        "log_points": _one_int(args.log_points, "--log-points", minimum=1),
        "seed": _one_int(args.seed, "--seed", minimum=0),
        "components": _one_int(args.components, "--components", minimum=2),
        "pairs": _one_int(args.pairs, "--pairs", minimum=1),
        "checkpoint_every": _one_int(args.checkpoint_every, "--checkpoint-every", minimum=1),
    }
    args.seed = spec["seed"]
    return args, spec


def _task(value):
    t = str(value).strip().lower()
    if t not in TASKS:
        raise SweepError(f"--task: unknown {value!r}; choose from {', '.join(TASKS)}")
    return t


# --------------------------------------------------------------------------- the grid


def settings_of(spec: dict, algorithm: str) -> list[dict]:
    """The meta-parameter settings of one algorithm: a list of dicts (HP_NAMES keys)."""
    rows = []
    for lr_mu in spec["lr_mu"]:
        sigmas = [lr_mu] if spec["lr_sigma"] is None else spec["lr_sigma"]
        pis = [lr_mu / 2] if spec["lr_pi"] is None else spec["lr_pi"]
        if "lr_pi" not in SWEPT[algorithm]:
            pis = [None]
        for lr_sigma, lr_pi in itertools.product(sigmas, pis):
            rows.append({"lr_mu": lr_mu, "lr_sigma": lr_sigma, "lr_pi": lr_pi})
    return rows


def group_name(algorithm: str, dims: int) -> str:
    return f"{algorithm.lower()}_d{dims}"


def setting_name(algorithm: str, dims: int, s: dict) -> str:
    parts = [group_name(algorithm, dims), f"mu{s['lr_mu']:g}", f"sg{s['lr_sigma']:g}"]
    if s["lr_pi"] is not None:
        parts.append(f"pi{s['lr_pi']:g}")
    return "_".join(parts)


def groups_of(spec: dict) -> list[dict]:
    """Every (algorithm, dimension) group with its settings and the spec that defines it."""
    out = []
    for algorithm in spec["algorithms"]:
        for dims in spec["dims"]:
            settings = settings_of(spec, algorithm)
            gspec = {k: spec[k] for k in ("task", "seeds", "runs", "evaluations", "log_points",
                                          "seed", "components", "pairs")}
            gspec.update(algorithm=algorithm, dims=dims, settings=settings)
            out.append({"name": group_name(algorithm, dims), "algorithm": algorithm,
                        "dims": dims, "settings": settings, "spec": gspec})
    return out


def make_strategy(algorithm: str, dims: int, spec: dict):
    """A group's strategy (its step sizes are per-run hyperparameters, set elsewhere)."""
    mixture = {} if algorithm == "PGPE" else {"num_components": spec["components"]}
    return paper.build(algorithm, dims, paper.RASTRIGIN_INTERVAL, num_pairs=spec["pairs"],
                         **mixture)


def run_axis_hyperparams(strategy, settings, num_seeds, runs):
    """Per-run hyperparameters: each setting repeated num_seeds * runs times."""
    reps = num_seeds * runs
    hp = strategy.default_hyperparams()
    values = {}
    for name in HP_NAMES:
        if name not in hp._fields:
            continue
        col = [getattr(hp, name) if s[name] is None else s[name] for s in settings]
        values[name] = np.repeat(np.asarray(col, np.float64), reps)
    return hp._replace(**values)


def group_key(seed: int, group: dict):
    import jax

    label = f"{group['name']}|seeds={','.join(map(str, group['spec']['seeds']))}"
    return jax.random.fold_in(jax.random.PRNGKey(seed), zlib.crc32(label.encode()) & 0x7FFFFFFF)


# --------------------------------------------------------------------------- running


def _paths(out: Path, name: str) -> dict[str, Path]:
    return {"npz": out / "groups" / f"{name}.npz", "json": out / "groups" / f"{name}.json",
            "ckpt": out / "checkpoints" / f"{name}.ckpt.npz"}


def _prepare_out(out: Path, spec: dict, *, resume: bool, overwrite: bool) -> None:
    if resume and overwrite:
        raise SweepError("--resume and --overwrite contradict each other; pass one of them")
    existing = [p for sub in ("groups", "checkpoints") for p in (out / sub).glob("*")]
    if overwrite:
        for sub in ("groups", "checkpoints", "settings"):
            shutil.rmtree(out / sub, ignore_errors=True)
        for f in ("summary.csv", "summary.json", "sweep.png", "sweep_config.json"):
            (out / f).unlink(missing_ok=True)
    elif existing and not resume:
        raise SweepError(f"--out {str(out)!r} already holds a sweep ({len(existing)} group or "
                         "checkpoint files); pass --resume to continue it or --overwrite to "
                         "start afresh")
    for sub in ("groups", "checkpoints", "settings"):
        (out / sub).mkdir(parents=True, exist_ok=True)


def _finished(paths: dict, group: dict) -> bool:
    if not (paths["npz"].exists() and paths["json"].exists()):
        return False
    try:
        stored = json.loads(paths["json"].read_text())["spec"]
    except (OSError, KeyError, json.JSONDecodeError) as err:
        raise SweepError(f"finished group file {str(paths['json'])!r} is unreadable ({err}); "
                         "delete it (and its .npz) to rerun the group") from None
    if stored != json.loads(json.dumps(group["spec"])):
        diffs = [f"{k}: stored {stored.get(k)!r}, now {group['spec'].get(k)!r}"
                 for k in sorted(set(stored) | set(group["spec"]))
                 if stored.get(k) != json.loads(json.dumps(group["spec"].get(k)))]
        raise SweepError(f"group {group['name']} in {str(paths['json'])!r} was run with other "
                         f"settings ({'; '.join(diffs)}); use another --out or --overwrite")
    return True


def run_group(group: dict, spec: dict, paths: dict, *, resume: bool, progress: bool,
              shard: str | None = None) -> float:
    """One ``jpgpe.optimize`` call for all settings x seeds x runs of a group (``shard``:
    its device layout, from ``--shard``; "pairs" changes results only by rounding)."""
    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    strategy = make_strategy(group["algorithm"], group["dims"], spec)
    num_seeds, runs = len(spec["seeds"]), spec["runs"]
    num_runs = len(group["settings"]) * num_seeds * runs
    if spec["evaluations"] < strategy.population_size:
        raise SweepError(f"--evaluations {spec['evaluations']} is less than one update of "
                         f"{group['algorithm']} ({strategy.population_size} evaluations)")
    hp = run_axis_hyperparams(strategy, group["settings"], num_seeds, runs)
    resumed = bool(resume and paths["ckpt"].exists())
    t0 = time.perf_counter()
    try:
        res = jpgpe.optimize(strategy, ras.rastrigin, group_key(spec["seed"], group),
                             num_evaluations=spec["evaluations"], num_runs=num_runs,
                             maximize=spec["task"] == "rastrigin-max", hyperparams=hp,
                             num_log_points=spec["log_points"], progress=progress,
                             checkpoint_path=str(paths["ckpt"]),
                             checkpoint_every=spec["checkpoint_every"], resume=resume,
                             shard=shard)
    except jpgpe.CheckpointError as err:
        raise SweepError(f"cannot resume group {group['name']} from its checkpoint: {err}") \
            from None
    jax.block_until_ready(res.best_reward)
    wall = time.perf_counter() - t0
    seeds = np.tile(np.repeat(np.asarray(spec["seeds"]), runs), len(group["settings"]))
    arrays = {"evaluations": np.asarray(res.evaluations), "best_reward": res.best_reward,
              "num_nonfinite": res.num_nonfinite, "seed": seeds,
              "setting": np.repeat(np.arange(len(group["settings"])), num_seeds * runs),
              **{k: np.asarray(getattr(res, k)) for k in CURVE_KEYS},
              **{f"hp_{k}": np.asarray(v) for k, v in zip(hp._fields, hp)}}
    tmp = paths["npz"].with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(paths["npz"])
    total = float(arrays["evaluations"][-1]) * num_runs
    records.write_json(paths["json"], {"spec": group["spec"], "strategy": repr(strategy),
                                      "population_size": strategy.population_size,
                                      "num_runs": num_runs, "wall_s": round(wall, 3),
                                      "evaluations_per_s": total / max(wall, 1e-9),
                                      "resumed": resumed})
    # the results file now marks the group finished: its checkpoint is no longer needed
    paths["ckpt"].unlink(missing_ok=True)
    return wall


# --------------------------------------------------------------------------- results


def summarize_group(out: Path, group: dict, spec: dict, meta: dict) -> tuple[list, dict]:
    """Per-setting files and table rows of a finished group (read back from its npz)."""
    from jpgpe.tasks import rastrigin as ras

    maximize = spec["task"] == "rastrigin-max"
    n = group["dims"]
    threshold = ras.reach_threshold(n, maximize=maximize)
    with np.load(_paths(out, group["name"])["npz"]) as z:
        data = {k: z[k] for k in z.files}
    rows, curves = [], {}
    for i, s in enumerate(group["settings"]):
        idx = np.nonzero(data["setting"] == i)[0]
        sub = {"evaluations": data["evaluations"],
               **{k: data[k][idx] for k in CURVE_KEYS + ("best_reward", "num_nonfinite")}}
        name = setting_name(group["algorithm"], n, s)
        summary = save_run(out / "settings", name, sub, meta, threshold=threshold,
                                  maximize=maximize, extra={"algorithm": group["algorithm"],
                                                            "dims": n, **s})
        quality = {k: np.asarray(ras.fraction_of_optimum(sub[k], n, maximize))
                   for k in ("best_so_far", "center_reward")}
        final_best = quality["best_so_far"][:, -1]
        per_seed = [float(final_best[data["seed"][idx] == z].mean()) for z in spec["seeds"]]
        reach = summary["reach_best_so_far"]
        rows.append({"algorithm": group["algorithm"], "dims": n,
                     "lr_mu": s["lr_mu"], "lr_sigma": s["lr_sigma"], "lr_pi": s["lr_pi"],
                     "runs": int(idx.size),
                     "best_quality_mean": float(final_best.mean()),
                     "best_quality_std": float(final_best.std()),
                     "best_quality_min": float(final_best.min()),
                     "center_quality_mean": float(quality["center_reward"][:, -1].mean()),
                     "final_best_value_mean": float(sub["best_so_far"][:, -1].mean()),
                     "reached": int(reach["reached"]),
                     "reach_evaluations_mean": reach["evaluations"]["mean"],
                     "seed_spread": float(np.max(per_seed) - np.min(per_seed)),
                     "setting": name})
        curves[f"{group['algorithm']} n={n} " + _short(s)] = {
            "evaluations": data["evaluations"], **quality}
    return rows, curves


def _short(s: dict) -> str:
    text = f"mu={s['lr_mu']:g} sg={s['lr_sigma']:g}"
    if s["lr_pi"] is not None:
        text += f" pi={s['lr_pi']:g}"
    return text


CSV_COLUMNS = ("algorithm", "dims", "lr_mu", "lr_sigma", "lr_pi", "runs",
               "best_quality_mean", "best_quality_std", "best_quality_min",
               "center_quality_mean", "final_best_value_mean", "reached",
               "reach_evaluations_mean", "seed_spread", "setting")


def write_summary(out: Path, rows: list, curves: dict, spec: dict, meta: dict,
                  max_plotted: int = 10) -> None:
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow(["" if r[c] is None else (f"{r[c]:.10g}" if isinstance(r[c], float)
                                                 else r[c]) for c in CSV_COLUMNS])
    best = {}
    for r in rows:
        key = f"{r['algorithm']} n={r['dims']}"
        if key not in best or r["best_quality_mean"] > best[key]["best_quality_mean"]:
            best[key] = r
    records.write_json(out / "summary.json", {"rows": rows, "best_per_group": best,
                                             "spec": spec, "meta": meta})
    ranked = sorted(zip(rows, curves), key=lambda rc: -rc[0]["best_quality_mean"])
    shown = {label: curves[label] for _, label in ranked[:max_plotted]}
    more = f" (best {max_plotted} of {len(rows)} settings)" if len(rows) > max_plotted else ""
    plots.plot_curves(out / "sweep.png", shown, keys=("center_reward", "best_so_far"),
                       ylabel="quality (1 = optimum)", hline=1.0,
                       title=f"sweep {spec['task']}{more}")


TABLE = ("algorithm", "dims", "lr_mu", "lr_sigma", "lr_pi", "runs",
         "best_quality_mean", "best_quality_std", "center_quality_mean",
         "final_best_value_mean", "reached", "reach_evaluations_mean")


def main(argv=None) -> dict:
    try:
        args, spec = resolve(argv)
        return _run(args, spec)
    except SweepError as err:
        print(f"sweep: error: {err}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None


def _run(args, spec) -> dict:
    out = Path(args.out)
    progress = cli.progress_enabled(args)
    groups = groups_of(spec)
    # validate every group's size before running anything
    for g in groups:
        pop = make_strategy(g["algorithm"], g["dims"], spec).population_size
        if spec["evaluations"] < pop:
            raise SweepError(f"--evaluations {spec['evaluations']} is less than one update of "
                             f"{g['algorithm']} ({pop} evaluations)")
    _prepare_out(out, spec, resume=args.resume, overwrite=args.overwrite)
    # on --resume, check every finished group against this sweep before running anything
    finished = {g["name"]: bool(args.resume and _finished(_paths(out, g["name"]), g))
                for g in groups}
    records.write_json(out / "sweep_config.json", spec)
    meta = records.metadata(args, task=spec["task"], spec=spec)
    num_settings = sum(len(g["settings"]) for g in groups)
    if progress:
        print(f"[sweep] {len(groups)} groups, {num_settings} settings x {len(spec['seeds'])} "
              f"seeds x {spec['runs']} runs, {spec['evaluations']:g} evaluations per run, "
              f"{spec['task']} -> {out}", flush=True)
    rows, curves = [], {}
    for gi, g in enumerate(groups):
        paths = _paths(out, g["name"])
        num_runs = len(g["settings"]) * len(spec["seeds"]) * spec["runs"]
        if finished[g["name"]]:
            if progress:
                print(f"[sweep] {gi + 1}/{len(groups)} {g['name']}: finished earlier, skipped",
                      flush=True)
        else:
            resuming = args.resume and paths["ckpt"].exists()
            if progress:
                print(f"[sweep] {gi + 1}/{len(groups)} {g['name']}: {len(g['settings'])} "
                      f"settings, {num_runs} vmapped runs"
                      + (" (resuming from checkpoint)" if resuming else ""), flush=True)
            run_group(g, spec, paths, resume=args.resume, progress=progress,
                      shard=cli.shard_layout(args))
        r, c = summarize_group(out, g, spec, meta)
        rows += r
        curves.update(c)
    write_summary(out, rows, curves, spec, meta)
    tables.print_table([{k: r[k] for k in TABLE} for r in rows],
                       title=f"sweep: {spec['task']}, quality = fraction of the optimum "
                             f"(1 = optimum), reached = runs within 0.1% of it")
    return {"experiment": EXPERIMENT, "out": str(out), "rows": rows}


if __name__ == "__main__":
    main()
