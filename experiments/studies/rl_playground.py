"""SyS-MPGPE vs PGPE on MuJoCo Playground swing-ups, with a linear and a small MLP policy.

Environments: ``PendulumSwingup`` and ``CartpoleSwingupSparse`` (sparse rewards, the paper's
kind of task) and ``CartpoleSwingup`` (dense). Each run searches the flat parameters of a
``jpgpe.rl`` policy with one strategy; every ``--log-every`` updates the search centre is
scored on fresh seeds (``--eval-episodes`` episodes, not counted in the budget). Writes
``<env>_<policy>.png`` (centre return against evaluations), ``summary.json`` (final centre
returns, settings) and ``manifest.json``. Needs the ``rl`` extra.

Until ``jpgpe.optimize`` takes an ``EnvTask`` (issue 13), the runs use the strategy verbs in
one compiled program: ``lax.scan`` over updates, ``vmap`` over runs.

    python -m experiments.studies.rl_playground --quick
    python -m experiments.studies.rl_playground --envs PendulumSwingup --policies linear
"""
from __future__ import annotations

import time

import jax
import numpy as np

from jpgpe import presets, rl

from experiments.lib import cli, plots, records

ENVS = ("PendulumSwingup", "CartpoleSwingupSparse", "CartpoleSwingup")
POLICIES = ("linear", "mlp")
ALGORITHMS = ("SysMPGPE", "PGPE")
MLP_HIDDEN = (16,)
QUICK = dict(runs=2, updates=4, log_every=2, episode_length=20, eval_episodes=2, pairs=2,
             envs=["PendulumSwingup"], policies=["linear"])


def build_parser():
    p = cli.make_parser("rl_playground", __doc__, module=__spec__.name, runs=10,
                        evaluations=1)
    p.add_argument("--envs", type=lambda s: s.split(","), default=None,
                   help=f"comma-separated Playground names (default {','.join(ENVS)})")
    p.add_argument("--policies", type=lambda s: s.split(","), default=None,
                   help=f"comma-separated, of {POLICIES} (default both; mlp hidden {MLP_HIDDEN})")
    p.add_argument("--updates", type=cli.positive_int, default=None,
                   help="updates per run (default 200)")
    p.add_argument("--log-every", type=cli.positive_int, default=None,
                   help="updates between centre evaluations (default 10)")
    p.add_argument("--pairs", type=cli.positive_int, default=None,
                   help="symmetric pairs per update (default 8)")
    p.add_argument("--episode-length", type=cli.positive_int, default=None,
                   help="time steps per episode (default 1000, Playground's)")
    p.add_argument("--eval-episodes", type=cli.positive_int, default=None,
                   help="fresh-seed episodes per centre evaluation (default 5)")
    p.add_argument("--components", type=cli.positive_int, default=4,
                   help="SyS-MPGPE's Gaussians per parameter (default 4)")
    p.add_argument("--lr", type=cli.positive_float, default=0.1,
                   help="lr_mu = lr_sigma (default 0.1); lr_pi is half of it")
    p.add_argument("--interval", type=cli.positive_float, default=1.0,
                   help="initial search interval (-x, x) of every parameter (default 1)")
    p.add_argument("--normalize-obs", action="store_true",
                   help="policies see running-normalised observations")
    return p


def make_task(env_name: str, policy_name: str, args) -> rl.EnvTask:
    env = rl.from_playground(env_name)
    spec = rl.check_env(env)
    if policy_name == "linear":
        policy = rl.LinearPolicy(spec.obs_size, spec.action_size)
    else:
        policy = rl.MLPPolicy(spec.obs_size, spec.action_size, hidden=MLP_HIDDEN)
    return rl.EnvTask(env, policy, episode_length=args.episode_length,
                      normalize_obs=args.normalize_obs)


def make_strategy(name: str, num_params: int, args):
    rates = dict(lr_mu=args.lr, lr_sigma=args.lr, lr_pi=args.lr / 2)
    extra = {"num_components": args.components} if name == "SysMPGPE" else {}
    return presets.build(name, num_params, (-args.interval, args.interval),
                         num_pairs=args.pairs, **rates, **extra)


def train(strategy, task: rl.EnvTask, key, args) -> np.ndarray:
    """Centre returns ``(runs, log points)``: every run's updates in one compiled scan."""
    num_logs = args.updates // args.log_every

    def update(carry, key):
        state, task_state = carry
        key_ask, key_eval = jax.random.split(key)
        population, ask_state = strategy.ask(key_ask, state)
        values, task_state = task.evaluate(population, key_eval, task_state)
        return (strategy.tell(state, ask_state, values), task_state), None

    def chunk(carry, key):
        keys = jax.random.split(key, args.log_every + 1)
        carry, _ = jax.lax.scan(update, carry, keys[:-1])
        centre = strategy.center(carry[0])
        score = task.evaluate_policy(centre, keys[-1], args.eval_episodes, carry[1])
        return carry, score

    def run(key):
        key_init, key_loop = jax.random.split(key)
        carry = (strategy.init(key_init), task.init_state(key_init))
        return jax.lax.scan(chunk, carry, jax.random.split(key_loop, num_logs))[1]

    return np.asarray(jax.jit(jax.vmap(run))(jax.random.split(key, args.runs)))


def main(argv=None) -> dict:
    parser = build_parser()
    args = cli.parse_args(parser, argv, defaults=dict(
        updates=200, log_every=10, pairs=8, episode_length=1000, eval_episodes=5,
        envs=list(ENVS), policies=list(POLICIES)), quick=QUICK)
    if args.updates < args.log_every:
        parser.error("--updates must be at least --log-every")
    meta = records.metadata(args)
    rows = []
    for env_name in args.envs:
        for policy_name in args.policies:
            task = make_task(env_name, policy_name, args)
            curves = {}
            for i, name in enumerate(ALGORITHMS):
                strategy = make_strategy(name, task.num_params, args)
                start = time.time()
                centre = train(strategy, task, jax.random.PRNGKey(args.seed + i), args)
                evals = (np.arange(centre.shape[1]) + 1) * args.log_every * \
                    strategy.population_size
                curves[presets.label(name)] = {"evaluations": evals, "center_reward": centre}
                rows.append({"env": env_name, "policy": policy_name, "algorithm": name,
                             "num_params": task.num_params, "repr": repr(strategy),
                             "final_center_return": centre[:, -1].tolist(),
                             "wall_s": round(time.time() - start, 1)})
                print(f"{env_name} {policy_name} {name}: final centre return "
                      f"{np.nanmean(centre[:, -1]):.3g} (mean of {args.runs} runs)")
            plots.plot_curves(args.out / f"{env_name}_{policy_name}.png", curves,
                              keys=("center_reward",), ylabel="return (fresh seeds)",
                              title=f"{env_name}, {policy_name} policy")
    records.write_summary(args.out, meta, rows, figure="rl_playground",
                          experiment="rl_playground")
    return {"rows": rows, "out": str(args.out)}


if __name__ == "__main__":
    main()
