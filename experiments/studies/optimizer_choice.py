"""Does a non-default optax transformation beat the paper's plain step? (the registered
study of ``docs/research/optimizer.md``).

A *cell* is (task, strategy); each cell runs five *arms* (:data:`ARMS`): the plain step,
``optax.adam(1.0)`` and ``jpgpe.clipup()``, the last two at the task's step sizes and at one
scale-matched set (:func:`arm_rates`). Cell c (its index in :data:`TASKS` × ``STRATEGIES``)
uses ``fold_in(key(seed), c)`` for every arm; each arm's runs are one vmapped
``jpgpe.optimize`` call. An arm wins a cell when its median final best is better than the
plain step's and their 95 % bootstrap intervals do not overlap (:func:`compare`); the option
stays iff some non-default arm wins a cell (:func:`verdict`).

Writes to ``--out``: ``cells.csv`` (one row per arm), ``summary.json`` (every arm with its
runs' final bests, the comparisons and the verdict), ``final_best.png``, ``manifest.json``.

    python -m experiments.studies.optimizer_choice --out results/optimizer_choice
    python -m experiments.studies.optimizer_choice --quick
    python -m experiments.studies.optimizer_choice --control --seed 1 \
        --out results/optimizer_choice/ellipsoid_control   # amendment 4: the step-size control
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

import jpgpe
from jpgpe.tasks.pendulum import Pendulum
from jpgpe.tasks.rastrigin import rastrigin

from experiments.lib import cli, plots, records
from experiments.studies.minimise_mixture import bootstrap_median

EXPERIMENT = "optimizer_choice"
STRATEGIES = ("PGPE", "SysMPGPE")
ARMS = ("plain", "adam", "adam_scaled", "clipup", "clipup_scaled")
RESAMPLES = 10_000
#: an arm of the pendulum task may take at most this long, else the task is left out
PENDULUM_LIMIT_S = 120.0
#: amendment 4: the plain step's α_μ = α_σ (α_π = α/2) of the control on the ellipsoid, PGPE
CONTROL_RATES = (0.02, 0.05)
#: quick sizes: dimension, evaluations (pendulum: episode steps)
QUICK = dict(dims=8, evaluations=2_000, steps=50)


@dataclasses.dataclass(frozen=True)
class Task:
    name: str
    num_params: int
    interval: tuple[float, float]
    maximize: bool
    rates: dict
    num_pairs: int
    evaluations: int
    make_fitness: Callable[[int], Callable]


def ellipsoid(x: jnp.ndarray) -> jnp.ndarray:
    """−Σᵢ 10^(6 i/(n−1)) (x_i − 1)² per row: ``(..., n) -> (...)``; maximum 0 at x = 1."""
    n = x.shape[-1]
    weights = 10.0 ** (6.0 * jnp.arange(n, dtype=x.dtype) / max(n - 1, 1))
    return -jnp.sum(weights * (x - 1.0) ** 2, axis=-1)


def tasks(quick: bool = False) -> dict[str, Task]:
    """The registered tasks, in their order (a cut for time removes them from the end)."""
    dims = QUICK["dims"] if quick else None
    evals = QUICK["evaluations"] if quick else None
    steps = QUICK["steps"] if quick else None
    fig2 = dict(lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625)
    ras = dict(num_params=dims or 200, interval=(-5.12, 5.12), rates=fig2, num_pairs=1,
               evaluations=evals or 200_000, make_fitness=lambda _: rastrigin)
    pendulum = Pendulum(simulator="analytic", **({"num_steps": steps} if steps else {}))
    return {t.name: t for t in (
        Task("rastrigin_max", maximize=True, **ras),
        Task("rastrigin_min", maximize=False, **ras),
        Task("ellipsoid", dims or 50, (-5.0, 5.0), True,
             dict(lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1), 4, evals or 200_000, lambda _: ellipsoid),
        Task("pendulum", pendulum.num_params, pendulum.init_interval, True,
             dict(lr_mu=0.05, lr_sigma=0.025, lr_pi=0.025), 1, evals or 20_000,
             lambda _: pendulum.rollout),
    )}


# --------------------------------------------------------------------------- arms


def initial_std(strategy: str, interval, num_components: int = 10) -> float:
    """σ₀ of the library's initial search distribution: width/√12 (PGPE), width/(K√2)."""
    width = interval[1] - interval[0]
    return width / math.sqrt(12.0) if strategy == "PGPE" else width / (num_components * math.sqrt(2.0))


def arm_rates(arm: str, strategy: str, task: Task) -> dict[str, float]:
    """The arm's step sizes: the task's, or the registered scale-matched set.

    ``adam_scaled``: α_μ·σ₀, α_σ·σ₀, α_π; ``clipup_scaled``: all three times σ₀√n/2.
    """
    rates = dict(task.rates)
    s0 = initial_std(strategy, task.interval)
    if arm == "adam_scaled":
        rates.update(lr_mu=rates["lr_mu"] * s0, lr_sigma=rates["lr_sigma"] * s0)
    elif arm == "clipup_scaled":
        c = s0 * math.sqrt(task.num_params) / 2.0
        rates = {k: v * c for k, v in rates.items()}
    if strategy == "PGPE":
        rates.pop("lr_pi")
    return rates


def arm_optimizer(arm: str):
    """``optimizer=`` of an arm (None: the plain step)."""
    base = arm.removesuffix("_scaled")
    return {"plain": None, "adam": optax.adam(1.0), "clipup": jpgpe.clipup()}[base]


def build(arm: str, strategy: str, task: Task):
    cls = {"PGPE": jpgpe.PGPE, "SysMPGPE": jpgpe.SysMPGPE}[strategy]
    return cls(task.num_params, task.interval, num_pairs=task.num_pairs,
               optimizer=arm_optimizer(arm), **arm_rates(arm, strategy, task))


def run_arm(arm: str, strategy: str, task: Task, key, runs: int, evaluations: int):
    """Final best values ``(runs,)`` of one arm (fitness units) and its wall-clock seconds."""
    t0 = time.perf_counter()
    res = jpgpe.optimize(build(arm, strategy, task), task.make_fitness(task.num_params), key,
                         num_evaluations=evaluations, num_runs=runs, maximize=task.maximize,
                         num_log_points=10, progress=False)
    best = np.asarray(jax.block_until_ready(res.best_reward), np.float64)
    return best, time.perf_counter() - t0


# --------------------------------------------------------------------------- analysis


def scores(values, maximize: bool) -> np.ndarray:
    """Values as "higher is better" (negated when minimising); non-finite ones the worst."""
    s = np.asarray(values, np.float64) * (1.0 if maximize else -1.0)
    return np.where(np.isfinite(s), s, -1e300)


def arm_stats(values, maximize: bool, seed) -> dict:
    """Median and its 95 % bootstrap CI, in the values' units and as scores."""
    s = scores(values, maximize)
    lo, hi = bootstrap_median(s, seed, RESAMPLES)
    sign = 1.0 if maximize else -1.0
    ends = sorted((sign * lo, sign * hi))
    return dict(median=sign * float(np.median(s)), ci95_lo=ends[0], ci95_hi=ends[1],
                score_median=float(np.median(s)), score_lo=lo, score_hi=hi)


def compare(arm: dict, plain: dict) -> str:
    """``win`` / ``lose`` / ``tie`` of an arm against the plain step (registered criterion)."""
    if arm["score_median"] > plain["score_median"] and arm["score_lo"] > plain["score_hi"]:
        return "win"
    if arm["score_median"] < plain["score_median"] and arm["score_hi"] < plain["score_lo"]:
        return "lose"
    return "tie"


def judge(rows: list[dict]) -> list[dict]:
    """Each row with its ``outcome`` against the plain arm of its cell (plain: ``-``)."""
    plain = {(r["task"], r["strategy"]): r for r in rows if r["arm"] == "plain"}
    return [{**r, "outcome": "-" if r["arm"] == "plain"
             else compare(r, plain[(r["task"], r["strategy"])])} for r in rows]


def verdict(rows: list[dict]) -> dict:
    """The decision rule: the option stays iff a non-default arm wins a cell."""
    wins = [f"{r['task']}/{r['strategy']}/{r['arm']}" for r in judge(rows)
            if r["outcome"] == "win"]
    return dict(decision="stays" if wins else "remove", wins=wins)


# --------------------------------------------------------------------------- the study


def pendulum_fits(task: Task, key, runs: int) -> tuple[bool, float]:
    """The registered time check: the plain PGPE arm at 1/20 of its budget, × 20 < limit."""
    _, wall = run_arm("plain", "PGPE", task, key, runs, task.evaluations // 20)
    return 20 * wall < PENDULUM_LIMIT_S, 20 * wall


def run_cell(task: Task, strategy: str, cell: int, args) -> tuple[list[dict], dict]:
    key = jax.random.fold_in(jax.random.key(args.seed), cell)
    evaluations = args.evaluations or task.evaluations
    rows, finals = [], {}
    for a, arm in enumerate(ARMS):
        best, wall = run_arm(arm, strategy, task, key, args.runs, evaluations)
        stats = arm_stats(best, task.maximize, [args.seed, cell, a])
        rows.append(dict(task=task.name, strategy=strategy, arm=arm, cell=cell,
                         runs=args.runs, evaluations=evaluations, **arm_rates(arm, strategy, task),
                         **stats, mean=float(best.mean()), min=float(best.min()),
                         max=float(best.max()), wall_s=round(wall, 1)))
        finals[arm] = best.tolist()
        print(f"{task.name:14s} {strategy:9s} {arm:14s} median {stats['median']:.6g} "
              f"[{stats['ci95_lo']:.6g}, {stats['ci95_hi']:.6g}]  {wall:.0f} s", flush=True)
    return rows, finals


def plot(path, rows: list[dict], finals: dict) -> None:
    plt = plots.pyplot()
    cells = list(dict.fromkeys((r["task"], r["strategy"]) for r in rows))
    fig, axes = plt.subplots(1, len(cells), figsize=(2.6 * len(cells), 3.6), squeeze=False)
    for ax, (task, strategy) in zip(axes[0], cells):
        for i, arm in enumerate(ARMS):
            v = np.asarray(finals[f"{task}/{strategy}"][arm])
            ax.plot(np.full(v.size, i) + np.linspace(-0.2, 0.2, v.size), v, ".", ms=3)
            ax.plot([i - 0.3, i + 0.3], [np.median(v)] * 2, "k-", lw=1)
        ax.set_xticks(range(len(ARMS)), ARMS, rotation=60, fontsize=7)
        if task == "ellipsoid":
            ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_title(f"{task}\n{strategy}", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("final best value (per run; bar: median)", fontsize=8)
    fig.tight_layout()
    plots.save(fig, path, dpi=80)
    plt.close(fig)


def parse(argv=None) -> argparse.Namespace:
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=20, evaluations=0)
    p.add_argument("--control", action="store_true",
                   help="run amendment 4's control instead (ellipsoid, PGPE, plain step at "
                        "the smaller step sizes of CONTROL_RATES)")
    p.add_argument("--tasks", default=None,
                   help="comma-separated tasks (default all, in the registered order)")
    args = cli.parse_args(p, argv, quick=dict(runs=3, evaluations=QUICK["evaluations"]))
    args.evaluations = args.evaluations or None  # None: each task's registered budget
    args.tasks = args.tasks.split(",") if args.tasks else list(tasks())
    return args


def control(args, meta) -> dict:
    """Amendment 4: PGPE's plain step at :data:`CONTROL_RATES` on the ellipsoid, with the
    keys of the ellipsoid PGPE cell at ``--seed``."""
    table = tasks(args.quick)
    task, name = table["ellipsoid"], "ellipsoid"
    cell = list(table).index(name) * len(STRATEGIES)
    key = jax.random.fold_in(jax.random.key(args.seed), cell)
    rows, finals = [], {}
    for i, lr in enumerate(CONTROL_RATES):
        t = dataclasses.replace(task, rates=dict(lr_mu=lr, lr_sigma=lr, lr_pi=lr / 2))
        best, wall = run_arm("plain", "PGPE", t, key, args.runs, args.evaluations or t.evaluations)
        stats = arm_stats(best, True, [args.seed, cell, 100 + i])
        rows.append(dict(task=name, strategy="PGPE", arm=f"plain_lr{lr}", cell=cell,
                         runs=args.runs, lr_mu=lr, lr_sigma=lr, **stats,
                         min=float(best.min()), max=float(best.max()), wall_s=round(wall, 1)))
        finals[f"plain_lr{lr}"] = best.tolist()
        print(f"control plain α={lr}: median {stats['median']:.6g} "
              f"[{stats['ci95_lo']:.6g}, {stats['ci95_hi']:.6g}]  {wall:.0f} s", flush=True)
    records.write_csv(args.out / "cells.csv", rows)
    records.write_summary(args.out, meta, rows, figure="study", experiment=EXPERIMENT,
                          final_best=finals)
    return {"rows": rows}


def main(argv=None) -> dict:
    args = parse(argv)
    meta = records.metadata(args)
    if args.control:
        return control(args, meta)
    table = tasks(args.quick)
    rows, finals, dropped = [], {}, {}
    for t, name in enumerate(args.tasks):
        task = table[name]
        if name == "pendulum" and not args.quick:
            fits, estimate = pendulum_fits(task, jax.random.key(args.seed), args.runs)
            if not fits:
                dropped[name] = f"one arm would take about {estimate:.0f} s (> {PENDULUM_LIMIT_S:.0f} s)"
                print(f"pendulum left out: {dropped[name]}", flush=True)
                continue
        for s, strategy in enumerate(STRATEGIES):
            cell = list(table).index(name) * len(STRATEGIES) + s
            cell_rows, cell_finals = run_cell(task, strategy, cell, args)
            rows += cell_rows
            finals[f"{name}/{strategy}"] = cell_finals
    rows = judge(rows)
    result = verdict(rows)
    records.write_csv(args.out / "cells.csv", rows)
    plot(args.out / "final_best.png", rows, finals)
    records.write_summary(args.out, meta, rows, figure="study", experiment=EXPERIMENT,
                          verdict=result, dropped=dropped, final_best=finals)
    print(f"verdict: {result}", flush=True)
    return result


if __name__ == "__main__":
    main()
