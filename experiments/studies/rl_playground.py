"""SyS-MPGPE vs PGPE on MuJoCo Playground swing-ups, with a linear and a small MLP policy.

Environments: ``PendulumSwingup`` and ``CartpoleSwingupSparse`` (sparse rewards, the paper's
kind of task) and ``CartpoleSwingup`` (dense). Every cell (environment x policy x
algorithm) is one ``jpgpe.optimize`` call on a :class:`jpgpe.rl.EnvTask`: ``--runs``
vmapped runs, a fresh environment key every update (both samples of a pair start from
the same states). The curves are ``optimize``'s ``center_reward``: the search centre's
return on one fresh-seed episode per log point and run (not counted in the budget). At
the end every run's final centre (``result.center_params``) is scored on
``--final-episodes`` fresh-seed episodes (``task.evaluate_policy``; the same seeds for
every algorithm of a cell). evosax's PGPE runs beside them when evosax is importable
(``pip install -e ".[compare]"``), else it is skipped.

Writes ``curves.npz`` (per cell: evaluations and the runs' centre / best / mean curves,
float32), ``summary.json`` (one row per cell, the SyS-MPGPE vs PGPE comparisons, the
settings), ``rl_playground.png`` (centre return against evaluations, one panel per
environment and policy) and ``manifest.json``. Needs the ``rl`` extra. The pre-registered
design and its CPU-size budget: docs/research/rl_playground.md.

``--lr-grid a,b,...`` runs the step-size pilot instead: one cell (the first of ``--envs``
and ``--policies``) per algorithm, the runs split over the step sizes (one ``optimize``
call, per-run hyperparameters), and writes ``pilot.json``.

    python -m experiments.studies.rl_playground --quick      # smoke test, ~75 s on 2 CPU cores
    python -m experiments.studies.rl_playground --envs PendulumSwingup --policies linear

The full default grid (12 cells x 10 runs) took 1121 s on the 2-core CPU.
"""
from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import jpgpe
from jpgpe import rl

from experiments import paper
from experiments.lib import cli, plots, records

ENVS = ("PendulumSwingup", "CartpoleSwingupSparse", "CartpoleSwingup")
SPARSE = ("PendulumSwingup", "CartpoleSwingupSparse")
POLICIES = ("linear", "mlp")
ALGORITHMS = ("SysMPGPE", "PGPE")
EVOSAX = "evosax-PGPE"
LABELS = {"SysMPGPE": "SyS-MPGPE", "PGPE": "PGPE", EVOSAX: "evosax PGPE"}
MLP_HIDDEN = (16,)
#: the pre-registered CPU-size defaults (docs/research/rl_playground.md)
DEFAULTS = dict(evaluations=3200, episode_length=500, pairs=4, components=10,
                lr={"SysMPGPE": 0.4, "PGPE": 0.4},
                lr_pi_ratio=0.5, interval=1.0, log_points=50, final_episodes=20,
                envs=list(ENVS), policies=list(POLICIES))
QUICK = dict(runs=2, evaluations=32, episode_length=20, pairs=2, log_points=2,
             final_episodes=2, envs=["PendulumSwingup"], policies=["linear"])
#: a run "solves" a task when its final centre's mean return is at least this share of T
SOLVED_FRACTION = 0.5
#: the significance level of the pre-registered comparisons (Holm over the cells)
ALPHA = 0.05


def _names(text: str) -> list[str]:
    return [t for t in text.replace(" ", "").split(",") if t]


def lr_option(text) -> dict:
    """``--lr``: ``0.1`` (both algorithms) or ``SysMPGPE=0.2,PGPE=0.1``."""
    if isinstance(text, dict):
        return dict(text)
    items = _names(str(text))
    if len(items) == 1 and "=" not in items[0]:
        value = cli.positive_float(items[0])
        return {name: value for name in ALGORITHMS}
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in ALGORITHMS:
            raise argparse.ArgumentTypeError(
                f"expected NAME=VALUE with NAME in {ALGORITHMS}, got {item!r}")
        out[name] = cli.positive_float(value)
    missing = [name for name in ALGORITHMS if name not in out]
    if missing:
        raise argparse.ArgumentTypeError(f"--lr gives no step size for {missing}")
    return out


def format_lr(lr: dict) -> str:
    return ",".join(f"{name}={value:g}" for name, value in lr.items())


def evosax_available() -> bool:
    try:
        import evosax.algorithms  # noqa: F401
    except ImportError:
        return False
    return True


def build_parser():
    p = cli.make_parser("rl_playground", __doc__, module=__spec__.name, runs=10,
                        evaluations=DEFAULTS["evaluations"],
                        log_points=DEFAULTS["log_points"])
    p.add_argument("--envs", type=_names, default=None,
                   help=f"comma-separated Playground names (default {','.join(ENVS)})")
    p.add_argument("--policies", type=_names, default=None,
                   help=f"comma-separated, of {POLICIES} (default both; mlp hidden {MLP_HIDDEN})")
    p.add_argument("--algorithms", type=_names, default=None,
                   help=f"comma-separated, of {ALGORITHMS + (EVOSAX,)} (default SysMPGPE,PGPE "
                        "and evosax-PGPE when evosax is importable)")
    p.add_argument("--pairs", type=cli.positive_int, default=None,
                   help=f"symmetric pairs per update (default {DEFAULTS['pairs']})")
    p.add_argument("--episode-length", type=cli.positive_int, default=None,
                   help=f"time steps per episode (default {DEFAULTS['episode_length']}; "
                        "Playground's own is 1000)")
    p.add_argument("--final-episodes", type=cli.positive_int, default=None,
                   help="fresh-seed episodes scoring each run's final centre (default "
                        f"{DEFAULTS['final_episodes']})")
    p.add_argument("--components", type=cli.positive_int, default=None,
                   help=f"SyS-MPGPE's Gaussians per parameter (default {DEFAULTS['components']})")
    p.add_argument("--lr", type=lr_option, default=None,
                   help="alpha_mu = alpha_sigma: one number for both algorithms, or per "
                        "algorithm, e.g. SysMPGPE=0.2,PGPE=0.1 (default "
                        f"{format_lr(DEFAULTS['lr'])}, from the pilot)")
    p.add_argument("--lr-pi-ratio", type=cli.positive_float, default=None,
                   help=f"alpha_pi / alpha_mu (default {DEFAULTS['lr_pi_ratio']})")
    p.add_argument("--interval", type=cli.positive_float, default=None,
                   help="initial search interval (-x, x) of every parameter (default "
                        f"{DEFAULTS['interval']})")
    p.add_argument("--normalize-obs", action="store_true",
                   help="policies see running-normalised observations (EnvTask's state)")
    p.add_argument("--lr-grid", type=cli.float_list, default=None,
                   help="run the step-size pilot over these alpha_mu = alpha_sigma values "
                        "(--runs split evenly over them) and write pilot.json")
    return p


# --------------------------------------------------------------------------- pieces


def make_task(env_name: str, policy_name: str, args) -> rl.EnvTask:
    env = rl.from_playground(env_name)
    spec = rl.check_env(env)
    if policy_name == "linear":
        policy = rl.LinearPolicy(spec.obs_size, spec.action_size)
    elif policy_name == "mlp":
        policy = rl.MLPPolicy(spec.obs_size, spec.action_size, hidden=MLP_HIDDEN)
    else:
        raise ValueError(f"unknown policy {policy_name!r}; allowed: {POLICIES}")
    return rl.EnvTask(env, policy, episode_length=args.episode_length,
                      normalize_obs=args.normalize_obs)


def make_strategy(name: str, num_params: int, args):
    interval = (-args.interval, args.interval)
    lr = args.lr[name]
    rates = dict(lr_mu=lr, lr_sigma=lr, min_factor=paper.PAPER_MIN_FACTOR)  # as registered
    if name == "SysMPGPE":
        return jpgpe.SysMPGPE(num_params, interval, num_components=args.components,
                              num_pairs=args.pairs, lr_pi=lr * args.lr_pi_ratio, **rates)
    if name == "PGPE":
        return jpgpe.PGPE(num_params, interval, num_pairs=args.pairs, **rates)
    raise ValueError(f"unknown algorithm {name!r}")


def cell_key(seed: int, env_name: str, policy_name: str, salt: int):
    """A key of its own for every cell and purpose (``salt``), from ``--seed``."""
    key = jax.random.PRNGKey(seed)
    for part in (ENVS.index(env_name) if env_name in ENVS else 99,
                 POLICIES.index(policy_name), salt):
        key = jax.random.fold_in(key, part)
    return key


def final_returns(task: rl.EnvTask, center_params, key, num_episodes: int,
                  fitness_state=None) -> np.ndarray:
    """Every run's final centre scored on ``num_episodes`` fresh-seed episodes; run r
    gets the r-th key of ``key`` whatever the algorithm (common seeds across algorithms)."""
    keys = jax.random.split(key, len(center_params))
    out = []
    for r, (flat, k) in enumerate(zip(center_params, keys)):
        state = None
        if fitness_state is not None and task.normalize_obs:
            state = jax.tree.map(lambda leaf: leaf[r], fitness_state)
        out.append(float(task.evaluate_policy(jnp.asarray(flat), k, num_episodes, state)))
    return np.asarray(out)


def run_jpgpe(name: str, task: rl.EnvTask, key, args, hyperparams=None):
    strategy = make_strategy(name, task.num_params, args)
    res = jpgpe.optimize(strategy, task, key, num_evaluations=args.evaluations,
                         num_runs=args.runs, num_log_points=args.log_points,
                         hyperparams=hyperparams, progress=cli.progress_enabled(args),
                         unroll=args.unroll)
    curves = {"evaluations": res.evaluations, "center_reward": res.center_reward,
              "best_so_far": res.best_so_far, "mean_reward": res.mean_reward}
    info = {"strategy": repr(strategy), "population_size": strategy.population_size,
            "updates": int(args.evaluations // strategy.population_size),
            "num_nonfinite": int(np.sum(res.num_nonfinite)),
            "best_reward": res.best_reward.tolist()}
    return curves, res.center_params, res.final_fitness_state, info


def run_evosax(task: rl.EnvTask, key, args):
    """evosax's PGPE (its defaults, initial sigma and mean as jpgpe's PGPE) on the same
    task in one compiled program: ``lax.scan`` over generations, ``vmap`` over runs."""
    from evosax.algorithms import PGPE as EvosaxPGPE

    n, population = task.num_params, 2 * args.pairs
    strategy = EvosaxPGPE(population_size=population, solution=jnp.zeros(n))
    std_init = 2 * args.interval / np.sqrt(12)  # jpgpe PGPE's initial sigma
    params = strategy.default_params.replace(std_init=float(std_init))
    generations = args.evaluations // population
    points = max(1, min(args.log_points, generations))
    per_point = generations // points
    if task.normalize_obs:
        raise ValueError("the evosax comparison does not carry observation statistics")

    def one_run(key):
        key, k_init, k_mean = jax.random.split(key, 3)
        mean = jax.random.uniform(k_mean, (n,), minval=-args.interval, maxval=args.interval)
        state = strategy.init(k_init, mean, params)

        def generation(carry, _):
            state, key, best = carry
            key, k_ask, k_env, k_tell = jax.random.split(key, 4)
            pop, state = strategy.ask(k_ask, state, params)
            values, _ = task.evaluate(pop, k_env, ())
            state, _ = strategy.tell(k_tell, pop, -values, state, params)  # evosax minimises
            return (state, key, jnp.maximum(best, jnp.max(values))), jnp.mean(values)

        def point(carry, _):
            carry, means = jax.lax.scan(generation, carry, None, length=per_point)
            k_center = jax.random.fold_in(carry[1], 2)
            center = task.evaluate(carry[0].mean[None], k_center, ())[0][0]
            return carry, (center, carry[2], jnp.mean(means))

        carry = (state, key, jnp.asarray(-jnp.inf))
        carry, (center, best, mean_r) = jax.lax.scan(point, carry, None, length=points)
        return carry[0].mean, center, best, mean_r

    means, center, best, mean_r = jax.jit(jax.vmap(one_run))(
        jax.random.split(key, args.runs))
    curves = {"evaluations": np.arange(1, points + 1) * per_point * population,
              "center_reward": np.asarray(center), "best_so_far": np.asarray(best),
              "mean_reward": np.asarray(mean_r)}
    info = {"strategy": f"evosax.PGPE(population_size={population}, std_init={std_init:.4g})",
            "population_size": population, "updates": int(points * per_point),
            "evosax_version": records.version_of("evosax"),
            "best_reward": np.asarray(best)[:, -1].tolist(),
            "note": "evosax defaults (centred-rank fitness shaping, its optimiser) except "
                    "std_init; the mean starts uniform in the interval"}
    return curves, np.asarray(means), None, info


# --------------------------------------------------------------------------- analysis


def summarize_returns(values: np.ndarray, threshold: float) -> dict:
    v = np.asarray(values, float)
    return {"mean": float(v.mean()), "std": float(v.std()), "median": float(np.median(v)),
            "min": float(v.min()), "max": float(v.max()),
            "solved": int((v >= threshold).sum()), "runs": int(v.size)}


def mann_whitney(a, b) -> tuple[float, float]:
    """Two-sided Mann-Whitney U of ``a`` vs ``b``: (U of a, p) (exact where scipy can)."""
    from scipy import stats

    both = np.concatenate([np.asarray(a, float), np.asarray(b, float)])
    if np.all(both == both[0]):
        return float(len(a) * len(b) / 2), 1.0  # every value tied (e.g. all zero returns)
    res = stats.mannwhitneyu(a, b, alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (same order as given)."""
    m = len(pvalues)
    order = np.argsort(pvalues)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * pvalues[i])
        adjusted[i] = min(1.0, running)
    return adjusted.tolist()


def compare(rows: list[dict]) -> list[dict]:
    """SyS-MPGPE vs PGPE on the final centre returns of every environment x policy cell."""
    by_cell = {}
    for row in rows:
        by_cell.setdefault((row["env"], row["policy"]), {})[row["algorithm"]] = row
    out = []
    for (env_name, policy_name), algs in by_cell.items():
        if "SysMPGPE" not in algs or "PGPE" not in algs:
            continue
        a = algs["SysMPGPE"]["final_center_return"]
        b = algs["PGPE"]["final_center_return"]
        u, p = mann_whitney(a, b)
        out.append({"env": env_name, "policy": policy_name, "sparse": env_name in SPARSE,
                    "median_sys_mpgpe": float(np.median(a)), "median_pgpe": float(np.median(b)),
                    "U_sys_mpgpe": u, "U_tie": len(a) * len(b) / 2, "p": p})
    for row, p_adj in zip(out, holm([r["p"] for r in out])):
        row["p_holm"] = p_adj
        if p_adj >= ALPHA:
            row["verdict"] = "undecided"
        else:  # U above n_a n_b / 2: SyS-MPGPE's returns tend to be the larger
            row["verdict"] = ("SyS-MPGPE higher" if row["U_sys_mpgpe"] > row["U_tie"]
                              else "PGPE higher")
    return out


def criterion(comparisons: list[dict]) -> dict:
    """The pre-registered claim: SyS-MPGPE's final centres beat PGPE's in >= 3 of the 4
    sparse cells (Holm-adjusted p < 0.05) and PGPE's are higher in none."""
    sparse = [c for c in comparisons if c["sparse"]]
    wins = sum(c["verdict"] == "SyS-MPGPE higher" for c in sparse)
    losses = sum(c["verdict"] == "PGPE higher" for c in sparse)
    return {"sparse_cells": len(sparse), "sys_mpgpe_higher": wins, "pgpe_higher": losses,
            "holds": bool(len(sparse) == 4 and wins >= 3 and losses == 0)}


# --------------------------------------------------------------------------- outputs


def plot_grid(path, cells: dict, args) -> None:
    """One panel per environment x policy: mean centre return over runs, +- std band, and
    the final centres' fresh-seed returns (mean, marker at the last point)."""
    plt = plots.pyplot()
    envs = [e for e in args.envs if any(k[0] == e for k in cells)]
    pols = [p for p in args.policies if any(k[1] == p for k in cells)]
    fig, axes = plt.subplots(len(pols), len(envs), figsize=(4.6 * len(envs), 3.5 * len(pols)),
                             dpi=90, squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, env_name in enumerate(envs):
        for i, policy_name in enumerate(pols):
            ax = axes[i][j]
            for c, (alg, cell) in enumerate(cells.get((env_name, policy_name), {}).items()):
                x = cell["evaluations"].astype(float)
                y = cell["center_reward"].astype(float)
                m, s = y.mean(0), y.std(0)
                color = colors[c % len(colors)]
                ax.plot(x, m, color=color, lw=1.4, label=f"{LABELS[alg]} (n={y.shape[0]})")
                ax.fill_between(x, m - s, m + s, color=color, alpha=0.18, lw=0)
                final = cell["final"]
                ax.errorbar([x[-1]], [final.mean()], yerr=[final.std()], fmt="o",
                            color=color, ms=4, capsize=3)
            ax.axhline(SOLVED_FRACTION * args.episode_length, color="k", lw=0.7, ls=":")
            ax.set_title(f"{env_name}, {policy_name}", fontsize=9)
            ax.set_xlabel("evaluations per run", fontsize=8)
            ax.set_ylabel(f"centre return (T={args.episode_length})", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("search centre on fresh seeds (line: 1 episode per point, mean +- std over "
                 f"runs; dot: final centre, {args.final_episodes} episodes)", fontsize=9)
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def save_curves(path, cells: dict) -> None:
    arrays = {}
    for (env_name, policy_name), algs in cells.items():
        for alg, cell in algs.items():
            stem = f"{env_name}/{policy_name}/{alg}"
            arrays[f"{stem}/evaluations"] = np.asarray(cell["evaluations"], np.int64)
            for key in ("center_reward", "best_so_far", "mean_reward", "final"):
                arrays[f"{stem}/{key}"] = np.asarray(cell[key], np.float32)
    np.savez_compressed(path, **arrays)


# --------------------------------------------------------------------------- main


def pilot(args, meta) -> dict:
    """The step-size pilot: one cell per algorithm, runs split over ``args.lr_grid``."""
    grid = list(args.lr_grid)
    if args.runs % len(grid):
        raise SystemExit(f"--runs {args.runs} must be a multiple of the {len(grid)} step sizes")
    per = args.runs // len(grid)
    env_name, policy_name = args.envs[0], args.policies[0]
    task = make_task(env_name, policy_name, args)
    lrs = np.repeat(np.asarray(grid, float), per)
    rows = []
    for i, name in enumerate(a for a in args.algorithms if a != EVOSAX):
        strategy = make_strategy(name, task.num_params, args)
        hp = strategy.default_hyperparams()._replace(
            lr_mu=lrs, lr_sigma=lrs, lr_pi=lrs * args.lr_pi_ratio)
        start = time.time()
        curves, centers, fstate, info = run_jpgpe(
            name, task, cell_key(args.seed, env_name, policy_name, 10 + i), args, hp)
        final = final_returns(task, centers, cell_key(args.seed, env_name, policy_name, 98),
                              args.final_episodes, fstate)
        for lr in grid:
            sel = lrs == lr
            rows.append({"algorithm": name, "lr_mu": lr, "lr_sigma": lr,
                         "lr_pi": lr * args.lr_pi_ratio if name == "SysMPGPE" else None,
                         "final_center_return": final[sel].tolist(),
                         "mean_final": float(final[sel].mean()),
                         "mean_center_curve": float(curves["center_reward"][sel].mean())})
            print(f"pilot {env_name} {policy_name} {name} lr {lr:g}: final centre "
                  f"{final[sel].mean():.4g} (runs {np.round(final[sel], 1).tolist()})")
        print(f"  {name}: {time.time() - start:.1f} s", flush=True)
    chosen = {}
    for name in {row["algorithm"] for row in rows}:
        mine = sorted((r for r in rows if r["algorithm"] == name), key=lambda r: r["lr_mu"])
        best = max(r["mean_final"] for r in mine)
        chosen[name] = next(r["lr_mu"] for r in mine if r["mean_final"] == best)  # ties: smaller
    print(f"pilot choice (highest mean final centre return, ties to the smaller): "
          f"--lr {format_lr(chosen)}")
    out = {"wall_s_total": records.elapsed(meta), "env": env_name, "policy": policy_name,
           "rule": "per algorithm, the step size with the highest mean final centre return; "
                   "ties to the smaller", "chosen_lr": chosen, "rows": rows, "meta": meta}
    records.write_json(args.out / "pilot.json", out)
    return out


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=DEFAULTS, quick=QUICK)
    if args.algorithms is None:
        args.algorithms = list(ALGORITHMS) + ([EVOSAX] if evosax_available() else [])
        if EVOSAX not in args.algorithms:
            print("evosax is not importable: its PGPE is skipped (pip install -e \".[compare]\")")
    for name in args.algorithms:
        if name not in ALGORITHMS + (EVOSAX,):
            parser.error(f"unknown algorithm {name!r}; allowed: {ALGORITHMS + (EVOSAX,)}")
    if EVOSAX in args.algorithms and not evosax_available():
        parser.error("evosax-PGPE needs evosax: pip install -e \".[compare]\"")
    for policy_name in args.policies:
        if policy_name not in POLICIES:
            parser.error(f"unknown policy {policy_name!r}; allowed: {POLICIES}")
    meta = records.metadata(args)
    if args.lr_grid:
        return pilot(args, meta)
    threshold = SOLVED_FRACTION * args.episode_length
    rows, cells = [], {}
    for env_name in args.envs:
        for policy_name in args.policies:
            task = make_task(env_name, policy_name, args)
            eval_key = cell_key(args.seed, env_name, policy_name, 99)
            for i, name in enumerate(args.algorithms):
                start = time.time()
                key = cell_key(args.seed, env_name, policy_name, i)
                if name == EVOSAX:
                    curves, centers, fstate, info = run_evosax(task, key, args)
                else:
                    curves, centers, fstate, info = run_jpgpe(name, task, key, args)
                final = final_returns(task, centers, eval_key, args.final_episodes, fstate)
                wall = time.time() - start
                cells.setdefault((env_name, policy_name), {})[name] = {**curves, "final": final}
                center = np.asarray(curves["center_reward"], float)
                rows.append({"env": env_name, "policy": policy_name, "algorithm": name,
                             "num_params": task.num_params, **info,
                             "evaluations_per_run": int(curves["evaluations"][-1]),
                             "final_center_return": final.tolist(),
                             "final": summarize_returns(final, threshold),
                             "center_curve_mean": float(center.mean()),
                             "center_curve_last_mean": float(center[:, -1].mean()),
                             "wall_s": round(wall, 1)})
                print(f"{env_name} {policy_name} {LABELS[name]}: final centre "
                      f"{final.mean():.4g} +- {final.std():.3g} (median {np.median(final):.4g}, "
                      f"solved {(final >= threshold).sum()}/{len(final)}), {wall:.0f} s",
                      flush=True)
    plot_grid(args.out / "rl_playground.png", cells, args)
    save_curves(args.out / "curves.npz", cells)
    comparisons = compare(rows)
    for c in comparisons:
        print(f"{c['env']} {c['policy']}: SyS-MPGPE median {c['median_sys_mpgpe']:.4g} vs PGPE "
              f"{c['median_pgpe']:.4g}, p = {c['p']:.3g} (Holm {c['p_holm']:.3g}): "
              f"{c['verdict']}")
    verdict = criterion(comparisons)
    print(f"pre-registered criterion (SyS-MPGPE higher in >= 3 of 4 sparse cells, PGPE in "
          f"none): {'holds' if verdict['holds'] else 'does not hold'} ({verdict})")
    records.write_summary(args.out, meta, rows, figure="rl_playground",
                          experiment="rl_playground", comparisons=comparisons,
                          criterion=verdict, solved_threshold=threshold,
                          settings={k: getattr(args, k) for k in (
                              "runs", "evaluations", "episode_length", "pairs", "components",
                              "lr", "lr_pi_ratio", "interval", "log_points", "final_episodes",
                              "normalize_obs", "algorithms")} | {"mlp_hidden": MLP_HIDDEN})
    return {"rows": rows, "comparisons": comparisons, "criterion": verdict,
            "out": str(args.out)}


if __name__ == "__main__":
    main()
