"""The readings factorial: which reading of the paper's open choices reproduces Figs. 2-4.

The registered study of ``docs/research/readings.md`` (cells, criteria, fallback, analysis).
A *reading* is one level of each of five choices the paper leaves open:

* S, the σ rule: ``pos`` (σ moved only by pairs with a positive factor) or ``all``;
* F, the σ/π factor floor: ``-1`` or ``none``;
* M, the normaliser m: ``best`` (best reward so far), ``known`` (the known optimum) or
  ``decay`` (a running maximum decaying towards the baseline, γ_m = 0.99 per update);
* B, the baseline timing: ``after`` (the factors use the old b) or ``before``;
* I, the initial σ of the mixture: ``cell`` (d/√2, the default) or ``wide`` (2·d/√2).

M = ``decay`` and B = ``before`` are not library options: the study's own strategy variants
(:mod:`experiments.studies.readings`) add them to SyS-MPGPE and MPGPE, and PGPE runs as
their SyS-MPGPE with K = 1 and α_π = 1 (the same maths as ``jpgpe.PGPE``).

Each reading runs SyS-MPGPE, PGPE (no I: its cells collapse) and MPGPE at the Fig. 2 and the
standard step sizes, maximising and minimising 200-D Rastrigin, 100 runs per cell. The cells
that share the static switches run as one vmapped ``jpgpe.optimize`` call (a *batch*) with
F, M and α given per run; batches run in the registered priority order under a time guard,
and every batch's numbers are written as soon as it ends.

Writes to ``--out`` (default ``results/readings_factorial/``): ``cells.csv``
(every cell: final best median and quartiles, fraction reached, evaluations to reach, quality
at 10⁴ ... 10⁵ evaluations), ``runs.npz`` (every run's final best and each cell's median
quality curve), ``readings.csv`` (the 48 readings against the registered criteria),
``summary.json`` (criteria, main effects, batch timings, meta), ``readings.png`` and
``manifest.json``.

    python -m experiments.studies.readings_factorial --quick          # tiny, CPU, seconds per batch
    python -m experiments.studies.readings_factorial --time-budget 400 # the registered run (GPU)
    python -m experiments.studies.readings_factorial --analyse results/readings_factorial
"""
from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from jpgpe import presets

from experiments import paper
from experiments.lib import cli, plots, records
from experiments.studies import readings

EXPERIMENT = "readings_factorial"
SIZES = paper.FIGURES["fig2"]  # Figs. 2-4 share n, runs and budget
LOG_POINTS = 100

ALGORITHMS = ("SysMPGPE", "PGPE", "MPGPE")
SIGMA_RULES = {"pos": True, "all": False}
FLOORS = {"-1": -1.0, "none": -math.inf}
NORMALISERS = ("best", "known", "decay")
#: γ_m of the ``decay`` normaliser (registered, not tuned)
DECAY_M = 0.99
BASELINE_TIMINGS = readings.BASELINE_TIMINGS
#: initial σ of the mixture as a multiple of the default d/√2
INIT_SIGMAS = {"cell": 1.0, "wide": 2.0}
ALPHAS = ("fig2", "standard")
DIRECTIONS = ("max", "min")

#: the committed ES comparators (results/fig3_rastrigin_min/es.npz, fig4_rastrigin_max_es/es.npz)
ES_FIG3_MEDIAN_F = 39.28
ES_FIG4_MEDIAN_QUALITY = 0.7611
#: quality at these evaluations is kept per cell (the slow-start criterion uses 2e4 and 5e4)
CHECKPOINTS = (10_000, 20_000, 50_000, 100_000)
BOOTSTRAP = 2000
STATUSES = ("pass", "marginal", "fail", "undecided")


def rates(algorithm: str, alpha: str) -> dict:
    if alpha == "standard":
        return dict(paper.STANDARD_RATES)
    return dict(paper.FIG2_MPGPE_RATES if algorithm == "MPGPE" else paper.FIG2_RATES)


@dataclasses.dataclass(frozen=True)
class Cell:
    index: int          # position in the full design's fixed order (its key)
    algorithm: str
    sigma_rule: str
    floor: str
    normaliser: str
    baseline: str
    init_sigma: str     # "-" for PGPE
    alpha: str
    direction: str

    @property
    def reading(self) -> tuple:
        return (self.sigma_rule, self.floor, self.normaliser, self.baseline, self.init_sigma)

    @property
    def tier(self) -> str:
        if self.algorithm != "MPGPE":
            return "A"
        if self.direction == "min":
            return "D"
        return "B" if self.alpha == "fig2" else "C"

    @property
    def static(self) -> tuple:
        """What one ``optimize`` call shares (MPGPE's α level too: it sets the tier)."""
        return (self.tier, self.algorithm, self.sigma_rule, self.baseline, self.init_sigma,
                self.direction, self.alpha if self.algorithm == "MPGPE" else "both")

    def name(self) -> str:
        return (f"{self.algorithm} S={self.sigma_rule} F={self.floor} M={self.normaliser} "
                f"B={self.baseline} I={self.init_sigma} a={self.alpha} {self.direction}")


def design() -> list[Cell]:
    """Every cell of the registered design, in its fixed order (480 cells)."""
    cells = []
    for alg in ALGORITHMS:
        inits = ("-",) if alg == "PGPE" else tuple(INIT_SIGMAS)
        for s, f, m, b, i, a, d in itertools.product(SIGMA_RULES, FLOORS, NORMALISERS,
                                                     BASELINE_TIMINGS, inits, ALPHAS, DIRECTIONS):
            cells.append(Cell(len(cells), alg, s, f, m, b, i, a, d))
    return cells


def batches(cells: list[Cell]) -> list[list[Cell]]:
    """The cells grouped into ``optimize`` calls, in the registered priority order: tier
    A (PGPE first, the cheapest, then SyS-MPGPE), B, C, D (Fig. 2 α first); within a tier
    S, B, I (default level first), direction. MPGPE's calls hold one α level each."""
    groups: dict[tuple, list[Cell]] = {}
    for c in cells:
        groups.setdefault(c.static, []).append(c)

    def order(key):
        tier, alg, s, b, i, d, a = key
        return (tier, {"PGPE": 0, "SysMPGPE": 1, "MPGPE": 2}[alg], a != "fig2",
                list(SIGMA_RULES).index(s), BASELINE_TIMINGS.index(b),
                0 if i in ("-", "cell") else 1, DIRECTIONS.index(d))

    return [groups[k] for k in sorted(groups, key=order)]


# --------------------------------------------------------------------------- running


def build_strategy(cell: Cell, n: int):
    """The cell's static configuration: a :mod:`~experiments.studies.readings` variant in the
    paper's protocol (one pair or sample per update; F, M and α come per run)."""
    low, high = paper.RASTRIGIN_INTERVAL
    kwargs = dict(sigma_positive_only=SIGMA_RULES[cell.sigma_rule], baseline_timing=cell.baseline,
                  min_factor=paper.PAPER_MIN_FACTOR)
    if cell.algorithm == "PGPE":
        return readings.ReadingSysMPGPE(n, (low, high), num_components=1, lr_pi=1.0, **kwargs)
    d = (high - low) / paper.NUM_COMPONENTS
    kwargs.update(num_components=paper.NUM_COMPONENTS,
                  init_std=INIT_SIGMAS[cell.init_sigma] * d / math.sqrt(2.0))
    if cell.algorithm == "MPGPE":
        return readings.ReadingMPGPE(n, (low, high), **kwargs)
    return readings.ReadingSysMPGPE(n, (low, high), **kwargs)


def batch_hyperparams(strategy, cells: list[Cell], runs: int, n: int):
    """Per-run hyperparameters of a batch: F, M and α of each cell, repeated ``runs`` times."""
    from jpgpe.tasks import rastrigin as ras

    cols = {k: [] for k in strategy.default_hyperparams()._fields}
    for c in cells:
        r = rates(c.algorithm, c.alpha)
        known = ras.rastrigin_max(n) if c.direction == "max" else 0.0  # in reward units
        values = dict(lr_mu=r["lr_mu"], lr_sigma=r["lr_sigma"],
                      lr_pi=r["lr_pi"] if c.algorithm != "PGPE" else 1.0,
                      max_reward=known if c.normaliser == "known" else math.nan,
                      min_factor=FLOORS[c.floor],
                      max_reward_decay=DECAY_M if c.normaliser == "decay" else 1.0)
        for k in cols:
            cols[k] += [values[k]] * runs
    return type(strategy.default_hyperparams())(**{k: np.asarray(v) for k, v in cols.items()})


def batch_keys(seed: int, cells: list[Cell], runs: int):
    import jax

    root = jax.random.key(seed)
    return jax.numpy.concatenate([jax.random.split(jax.random.fold_in(root, c.index), runs)
                                  for c in cells])


def cell_record(cell: Cell, evaluations: np.ndarray, best: np.ndarray, n: int) -> dict:
    """The numbers of one cell from its runs' best-so-far curves ``(runs, L)``."""
    from jpgpe.tasks import rastrigin as ras

    maximize = cell.direction == "max"
    quality = ras.fraction_of_optimum(best.astype(np.float64), n, maximize)
    final_f, final_q = best[:, -1].astype(np.float64), quality[:, -1]
    reached = final_q >= ras.REACH_FRACTION
    hit = quality >= ras.REACH_FRACTION
    first = np.where(hit.any(1), evaluations[np.argmax(hit, axis=1)], np.nan)
    rec = dict(dataclasses.asdict(cell), tier=cell.tier, runs=int(best.shape[0]),
               final_f_median=float(np.median(final_f)),
               final_f_q1=float(np.percentile(final_f, 25)),
               final_f_q3=float(np.percentile(final_f, 75)),
               final_quality_median=float(np.median(final_q)),
               final_quality_q1=float(np.percentile(final_q, 25)),
               final_quality_q3=float(np.percentile(final_q, 75)),
               reached=int(reached.sum()), fraction_reached=float(reached.mean()),
               reach_evaluations_median=(float(np.nanmedian(first)) if reached.any() else None))
    for e in CHECKPOINTS:
        idx = np.searchsorted(evaluations, e, side="right") - 1
        rec[f"quality_at_{e}"] = float(np.median(quality[:, idx])) if idx >= 0 else None
    return rec


def run_batch(cells: list[Cell], strategies: dict, args) -> tuple[list[dict], dict]:
    import jax
    import jpgpe
    from jpgpe.tasks import rastrigin as ras

    n, R = args.dims, args.runs
    head = cells[0]
    key = (head.algorithm, head.sigma_rule, head.baseline, head.init_sigma)
    if key not in strategies:  # one object per static configuration: its programs are reused
        strategies[key] = build_strategy(head, n)
    s = strategies[key]
    hp = batch_hyperparams(s, cells, R, n)
    t0 = time.time()
    res = jpgpe.optimize(s, ras.rastrigin, batch_keys(args.seed, cells, R),
                         num_evaluations=args.evaluations, num_runs=len(cells) * R,
                         maximize=head.direction == "max", hyperparams=hp,
                         num_log_points=args.log_points, progress=False, unroll=args.unroll)
    best = np.asarray(jax.block_until_ready(res.best_so_far))
    wall = time.time() - t0
    ev = np.asarray(res.evaluations, np.float64)
    recs, curves = [], {}
    for j, c in enumerate(cells):
        b = best[j * R:(j + 1) * R]
        recs.append(cell_record(c, ev, b, n))
        q = ras.fraction_of_optimum(b.astype(np.float64), n, c.direction == "max")
        curves[c.index] = dict(final_f=b[:, -1].astype(np.float32),
                               median_quality=np.median(q, 0).astype(np.float32))
    timing = dict(batch=head.static, cells=len(cells), runs=len(cells) * R, wall_s=round(wall, 2),
                  updates=int(args.evaluations // s.population_size),
                  nonfinite=int(np.sum(res.num_nonfinite)))
    return recs, dict(timing, curves=curves, evaluations=ev)


# --------------------------------------------------------------------------- analysis


def _bootstrap_median(values, rng) -> tuple[float, float]:
    v = np.asarray(values, np.float64)
    idx = rng.integers(0, v.size, (BOOTSTRAP, v.size))
    med = np.median(v[idx], axis=1)
    return float(np.percentile(med, 2.5)), float(np.percentile(med, 97.5))


def _combine(parts: list[str]) -> str:
    if "undecided" in parts:
        return "undecided"
    if "fail" in parts:
        return "fail"
    return "marginal" if "marginal" in parts else "pass"


def _test(holds: bool, interval=None, bound=None) -> str:
    """pass/fail on the point estimate; marginal when it holds but ``bound`` lies in the
    95 % bootstrap ``interval``."""
    if not holds:
        return "fail"
    if interval is not None and bound is not None and interval[0] <= bound <= interval[1]:
        return "marginal"
    return "pass"


def analyse(records_: list[dict], finals: dict, n: int) -> dict:
    """The registered criteria per reading, and the main effects (descriptive)."""
    from jpgpe.tasks import rastrigin as ras

    rng = np.random.default_rng(0)
    by = {(r["algorithm"], r["sigma_rule"], r["floor"], r["normaliser"], r["baseline"],
           r["init_sigma"], r["alpha"], r["direction"]): r for r in records_}

    def cell(alg, reading, alpha, direction):
        s, f, m, b, i = reading
        return by.get((alg, s, f, m, b, "-" if alg == "PGPE" else i, alpha, direction))

    def q_final(rec):
        return ras.fraction_of_optimum(finals[rec["index"]].astype(np.float64), n,
                                       rec["direction"] == "max")

    rows = []
    for reading in itertools.product(SIGMA_RULES, FLOORS, NORMALISERS, BASELINE_TIMINGS,
                                     INIT_SIGMAS):
        row = dict(zip(("sigma_rule", "floor", "normaliser", "baseline", "init_sigma"), reading))
        # Fig. 2
        sy, pg, mp = (cell(a, reading, "fig2", "max") for a in ALGORITHMS)
        if None in (sy, pg, mp):
            fig2 = "undecided"
        else:
            ci = _bootstrap_median(q_final(pg), rng)
            fig2 = _combine([_test(sy["reached"] >= 0.9 * sy["runs"]),
                             _test(pg["reached"] <= 0.1 * pg["runs"]),
                             _test(pg["final_quality_median"] <= 0.95, ci, 0.95),
                             _test(mp["reached"] <= 0.1 * mp["runs"])])
            row.update(fig2_sys_reached=sy["reached"], fig2_sys_reach_evals=sy["reach_evaluations_median"],
                       fig2_pgpe_quality=pg["final_quality_median"], fig2_pgpe_reached=pg["reached"],
                       fig2_mpgpe_reached=mp["reached"], fig2_mpgpe_quality=mp["final_quality_median"])
        # MPGPE's slow start (medians of the median curves; intervals not bootstrapped)
        if None in (sy, pg, mp):
            slow = "undecided"
        else:
            a20 = [r["quality_at_20000"] for r in (mp, sy, pg)]
            a50 = [r["quality_at_50000"] for r in (mp, sy)]
            slow = _combine([_test(a20[0] < a20[1]), _test(a20[0] < a20[2]),
                             _test(a50[0] < a50[1])])
            row.update(slow_mpgpe_q20k=a20[0], slow_sys_q20k=a20[1], slow_pgpe_q20k=a20[2],
                       slow_mpgpe_q50k=a50[0], slow_sys_q50k=a50[1])
        # Fig. 3
        sy3, pg3 = cell("SysMPGPE", reading, "standard", "min"), cell("PGPE", reading, "standard", "min")
        if None in (sy3, pg3):
            fig3 = "undecided"
        else:
            fs, fp = finals[sy3["index"]].astype(np.float64), finals[pg3["index"]].astype(np.float64)
            ms, mpm = np.median(fs), np.median(fp)
            both_reached = max(ms, mpm) <= ras.reach_threshold(n, maximize=False)
            ratio = max(ms, mpm) / max(min(ms, mpm), 1e-12)
            a = (np.median(fs[rng.integers(0, fs.size, (BOOTSTRAP, fs.size))], axis=1),
                 np.median(fp[rng.integers(0, fp.size, (BOOTSTRAP, fp.size))], axis=1))
            rb = np.maximum(*a) / np.maximum(np.minimum(*a), 1e-12)
            rci = (float(np.percentile(rb, 2.5)), float(np.percentile(rb, 97.5)))
            near = "pass" if both_reached else _test(ratio <= 2.0, rci, 2.0)
            fig3 = _combine([_test(ms < ES_FIG3_MEDIAN_F, _bootstrap_median(fs, rng), ES_FIG3_MEDIAN_F),
                             _test(mpm < ES_FIG3_MEDIAN_F, _bootstrap_median(fp, rng), ES_FIG3_MEDIAN_F),
                             near])
            row.update(fig3_sys_f=float(ms), fig3_pgpe_f=float(mpm), fig3_ratio=float(ratio))
        # Fig. 4
        sy4, pg4 = cell("SysMPGPE", reading, "standard", "max"), cell("PGPE", reading, "standard", "max")
        if None in (sy4, pg4):
            fig4 = fig4_main = "undecided"
        else:
            qs, qp = q_final(sy4), q_final(pg4)
            cs, cp = _bootstrap_median(qs, rng), _bootstrap_median(qp, rng)
            ms, mpm = float(np.median(qs)), float(np.median(qp))
            fig4_main = _test(ms >= ES_FIG4_MEDIAN_QUALITY + 0.05, cs, ES_FIG4_MEDIAN_QUALITY + 0.05)
            fig4 = _combine([fig4_main,
                             _test(mpm < ES_FIG4_MEDIAN_QUALITY, cp, ES_FIG4_MEDIAN_QUALITY),
                             _test(mpm >= ES_FIG4_MEDIAN_QUALITY - 0.05, cp,
                                   ES_FIG4_MEDIAN_QUALITY - 0.05)])
            row.update(fig4_sys_quality=ms, fig4_pgpe_quality=mpm)
        row.update(fig2=fig2, slow_start=slow, fig3=fig3, fig4=fig4, fig4_sys_vs_es=fig4_main,
                   all=_combine([fig2, slow, fig3, fig4]))
        rows.append(row)

    effects = {}
    for alg, alpha, d in itertools.product(ALGORITHMS, ALPHAS, DIRECTIONS):
        recs = [r for r in records_ if (r["algorithm"], r["alpha"], r["direction"]) == (alg, alpha, d)]
        if not recs:
            continue
        block = {}
        for factor, levels in (("sigma_rule", SIGMA_RULES), ("floor", FLOORS),
                               ("normaliser", NORMALISERS), ("baseline", BASELINE_TIMINGS),
                               ("init_sigma", INIT_SIGMAS)):
            if alg == "PGPE" and factor == "init_sigma":
                continue
            block[factor] = {lv: float(np.median([r["final_quality_median"] for r in recs
                                                  if r[factor] == lv]))
                             for lv in levels if any(r[factor] == lv for r in recs)}
        effects[f"{alg} {alpha} {d}"] = block
    counts = {k: {s: sum(r[k] == s for r in rows) for s in STATUSES}
              for k in ("fig2", "slow_start", "fig3", "fig4", "fig4_sys_vs_es", "all")}
    return dict(readings=rows, counts=counts, main_effects_median_final_quality=effects)


# --------------------------------------------------------------------------- files


def _write_csv(path: Path, rows: list[dict]) -> None:
    if rows:
        records.write_csv(path, rows)


def write_cells(out: Path, recs: list[dict], curves: dict, evaluations) -> None:
    recs = sorted(recs, key=lambda r: r["index"])
    _write_csv(out / "cells.csv", recs)
    idx = np.asarray(sorted(curves), np.int32)
    if idx.size:
        np.savez_compressed(out / "runs.npz", cell_index=idx,
                            final_f=np.stack([curves[i]["final_f"] for i in idx]),
                            median_quality=np.stack([curves[i]["median_quality"] for i in idx]),
                            evaluations=np.asarray(evaluations, np.float64))


#: the text columns of ``cells.csv`` (the rest are numbers, or empty for None)
TEXT_COLUMNS = ("algorithm", "sigma_rule", "floor", "normaliser", "baseline", "init_sigma",
                "alpha", "direction", "tier")


def _cell_from_csv(row: dict) -> dict:
    def number(v):
        return None if v == "" else (int(v) if v.lstrip("-").isdigit() else float(v))

    return {k: v if k in TEXT_COLUMNS else number(v) for k, v in row.items()}


def load_cells(out: Path) -> tuple[list[dict], dict]:
    """The cells a folder holds and their runs' final best (none if no batch ran)."""
    if not (out / "cells.csv").exists():
        return [], {}
    with open(out / "cells.csv", newline="") as f:
        recs = [_cell_from_csv(r) for r in csv.DictReader(f)]
    z = np.load(out / "runs.npz")
    return recs, {int(i): f for i, f in zip(z["cell_index"], z["final_f"])}


def plot_readings(path: Path, analysis: dict, recs: list[dict]) -> None:
    plt = plots.pyplot()
    rows = analysis["readings"]
    labels = [f"S={r['sigma_rule']} F={r['floor']} M={r['normaliser']} B={r['baseline']} "
              f"I={r['init_sigma']}" for r in rows]
    crit = ("fig2", "slow_start", "fig3", "fig4", "all")
    code = {"pass": 3, "marginal": 2, "fail": 0, "undecided": 1}
    grid = np.array([[code[r[c]] for c in crit] for r in rows], float)
    combos = [(a, al, d) for a in ALGORITHMS for al in ALPHAS for d in DIRECTIONS]
    by = {(r["algorithm"], r["sigma_rule"], r["floor"], r["normaliser"], r["baseline"],
           r["init_sigma"], r["alpha"], r["direction"]): r for r in recs}
    q = np.full((len(rows), len(combos)), np.nan)
    for i, r in enumerate(rows):
        for j, (a, al, d) in enumerate(combos):
            rec = by.get((a, r["sigma_rule"], r["floor"], r["normaliser"], r["baseline"],
                          "-" if a == "PGPE" else r["init_sigma"], al, d))
            if rec is not None:
                q[i, j] = rec["final_quality_median"]
    fig, axes = plt.subplots(1, 2, figsize=(17, 15), gridspec_kw=dict(width_ratios=[1, 2.4]))
    cmap = plt.matplotlib.colors.ListedColormap(["#d7301f", "#bbbbbb", "#fdae61", "#1a9850"])
    axes[0].imshow(grid, cmap=cmap, vmin=-0.5, vmax=3.5, aspect="auto")
    axes[0].set_xticks(range(len(crit)), crit, rotation=45)
    axes[0].set_yticks(range(len(rows)), labels, fontsize=7)
    axes[0].set_title("criteria: green pass, orange marginal,\nred fail, grey not run")
    im = axes[1].imshow(q, cmap="viridis", vmin=0.6, vmax=1.0, aspect="auto")
    for i, j in itertools.product(range(q.shape[0]), range(q.shape[1])):
        if np.isfinite(q[i, j]):
            axes[1].text(j, i, f"{q[i, j]:.3f}", ha="center", va="center", fontsize=5,
                         color="w" if q[i, j] < 0.85 else "k")
    axes[1].set_xticks(range(len(combos)), [f"{presets.label(a)}\n{al} {d}" for a, al, d in combos],
                       fontsize=7, rotation=90)
    axes[1].set_yticks([])
    runs = sorted({r["runs"] for r in recs})
    axes[1].set_title(f"median final quality of the best sample (1 = optimum), {runs} runs a cell")
    fig.colorbar(im, ax=axes[1], fraction=0.03)
    fig.tight_layout()
    plots.save(fig, path, dpi=90)
    plt.close(fig)


def finish(out: Path, recs: list[dict], finals: dict, n: int, meta: dict, timings: list) -> dict:
    analysis = analyse(recs, finals, n)
    _write_csv(out / "readings.csv", analysis["readings"])
    ran = {r["index"] for r in recs}
    not_run = [c.name() for c in design() if c.index not in ran]
    summary = dict(meta=meta, timings=timings, cells_run=len(ran), cells_not_run=not_run,
                   criteria_counts=analysis["counts"],
                   main_effects_median_final_quality=analysis["main_effects_median_final_quality"],
                   es_comparators=dict(fig3_median_f=ES_FIG3_MEDIAN_F,
                                       fig4_median_quality=ES_FIG4_MEDIAN_QUALITY))
    records.write_json(out / "summary.json", summary)
    try:
        if recs:
            plot_readings(out / "readings.png", analysis, recs)
    except Exception as exc:  # a plot must not cost the numbers
        print("plot failed:", exc)
    records.write_manifest(out, meta, figure="study", experiment=EXPERIMENT)
    return summary


# --------------------------------------------------------------------------- main


def build_parser():
    p = cli.make_parser(EXPERIMENT, __doc__, module=__spec__.name, runs=SIZES.runs,
                        evaluations=SIZES.evaluations, log_points=LOG_POINTS)
    cli.add_dims_option(p, SIZES)
    p.add_argument("--time-budget", type=cli.positive_float, default=400.0,
                   help="seconds of this script after which no new batch starts (the "
                        "registered fallback; default 400)")
    p.add_argument("--first-batch-s", type=cli.positive_float, default=30.0,
                   help="predicted seconds of an algorithm's first batch (default 30)")
    p.add_argument("--tiers", default="A,B,C,D", help="tiers to run (default A,B,C,D)")
    p.add_argument("--analyse", type=Path, default=None,
                   help="run nothing: redo the analysis of a results folder")
    return p


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(dims=SIZES.num_params),
                          quick=dict(runs=3, evaluations=4000, log_points=20, dims=20))
    if args.analyse is not None:
        recs, finals = load_cells(args.analyse)
        old = json.loads((args.analyse / "summary.json").read_text())
        meta = old["meta"]  # the run's own wall time, not the time since it started
        meta.setdefault("wall_s", old["timings"][-1]["elapsed_s"] if old["timings"] else None)
        return finish(args.analyse, recs, finals, meta["args"]["dims"], meta, old["timings"])
    tiers = {t.strip() for t in args.tiers.split(",") if t.strip()}
    if not tiers <= {"A", "B", "C", "D"}:
        parser.error(f"--tiers must be a subset of A,B,C,D, got {args.tiers!r}")

    import jax

    meta = records.metadata(args, task=f"rastrigin-{args.dims}d",
                            preregistration="docs/research/readings.md",
                            devices=[str(d) for d in jax.devices()],
                            commit_env=os.environ.get("JPGPE_COMMIT"))
    start = time.time()
    recs, curves, timings, last = [], {}, [], {}
    strategies: dict = {}
    evaluations = None
    todo = [b for b in batches(design()) if b[0].tier in tiers]
    for k, cells in enumerate(todo):
        alg = cells[0].algorithm
        prev = last.get(alg)
        predicted = args.first_batch_s if prev is None else prev[0] * max(1.0, len(cells) / prev[1])
        elapsed = time.time() - start
        if elapsed + predicted > args.time_budget:
            print(f"time guard: {elapsed:.0f} s + predicted {predicted:.0f} s > "
                  f"{args.time_budget:.0f} s; {len(todo) - k} batches not run", flush=True)
            break
        got, info = run_batch(cells, strategies, args)
        recs += got
        curves.update(info.pop("curves"))
        evaluations = info.pop("evaluations")
        info["elapsed_s"] = round(time.time() - start, 1)
        timings.append(info)
        last[alg] = (info["wall_s"], len(cells))
        print(f"[{k + 1}/{len(todo)}] {info['batch']} {info['runs']} runs {info['wall_s']:.1f} s "
              f"(at {info['elapsed_s']:.0f} s)", flush=True)
        write_cells(args.out, recs, curves, evaluations)
        records.write_json(args.out / "summary.json", dict(meta=meta, timings=timings))
    finals = {i: c["final_f"] for i, c in curves.items()}
    meta["wall_s"] = records.elapsed(meta)
    summary = finish(args.out, recs, finals, args.dims, meta, timings)
    print(json.dumps(summary["criteria_counts"]), flush=True)
    return summary


if __name__ == "__main__":
    main()
