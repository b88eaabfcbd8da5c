"""Where SyS-MPGPE's mixture stalls when minimising Rastrigin: a trace over one run set.

Runs ``--runs`` SyS-MPGPE runs (Fig. 2 step sizes, one pair per update; ``--options``: JSON
of extra strategy options, with the keys ``bound_means`` and ``prune`` of
:data:`experiments.studies.minimise_mixture.SETTINGS` for the post-step transforms) and
prints, at ``--points`` points, the medians over runs of: best f so far, the centre's f,
the mean max π, the fractions of coordinates whose heaviest component sits at 0 (|μ| < 0.3)
or at ±1, the fraction with *any* component at 0 and the π there, the heaviest component's
σ and the median σ of all components. With ``--noise`` it also prints, at a few points of
the first run, the standard deviation of a pair's mean f over 4000 fresh pairs from that
state (all noise; ε only, the heaviest components; component choice only, ε = 0) beside
m − b: the noise the π update's per-coordinate signal (≈ 1 unit of f between the minima at
0 and ±1) has to beat.

    python -m experiments.studies.minimise_mixture_trace --options '{"sigma_positive_only": false}'
    python -m experiments.studies.minimise_mixture_trace --maximise --options '{...}'
"""
from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from jpgpe.tasks.rastrigin import rastrigin

from experiments.studies.minimise_mixture import build


def summary(mix, best, sign):
    """The traced statistics of one state's mixture (medians are taken over runs later)."""
    heavy = jnp.argmax(mix.weights, 0)[None]
    hm = jnp.take_along_axis(mix.means, heavy, 0)[0]
    at0 = jnp.abs(mix.means) < 0.3
    return dict(best=sign * best, centre_f=rastrigin(hm), max_pi=mix.weights.max(0).mean(),
                heavy_at_0=(jnp.abs(hm) < 0.3).mean(),
                heavy_at_1=((jnp.abs(hm) > 0.7) & (jnp.abs(hm) < 1.3)).mean(),
                any_at_0=at0.any(0).mean(), pi_at_0=jnp.where(at0, mix.weights, 0).sum(0).mean(),
                heavy_sigma=jnp.median(jnp.take_along_axis(mix.stds, heavy, 0)),
                all_sigma=jnp.median(mix.stds))


def trace(strategy, runs: int, updates: int, points: int, sign: float, seed: int):
    """``(statistics per point, states per point)`` of ``runs`` runs, batched over runs."""
    def one_run(key):
        def step(carry, _):
            state, key, best = carry
            key, k = jax.random.split(key)
            pop, ask = strategy.ask(k, state)
            f = rastrigin(pop)
            return (strategy.tell(state, ask, sign * f), key, jnp.maximum(best, (sign * f).max())), None

        def chunk(carry, _):
            carry, _ = jax.lax.scan(step, carry, None, length=updates // points)
            return carry, (summary(carry[0].mixture, carry[2], sign), carry[0])

        k0, key = jax.random.split(key)
        return jax.lax.scan(chunk, (strategy.init(k0), key, -jnp.inf), None, length=points)[1]

    out = jax.jit(jax.vmap(one_run))(jax.random.split(jax.random.key(seed), runs))
    return jax.tree.map(np.asarray, out)


def pair_noise(strategy, state, key, pairs: int = 4000) -> dict:
    """sd of the pair's mean f from ``state``: all, ε only (heaviest comps), choice only."""
    mix = state.mixture
    _, asks = jax.vmap(lambda k: strategy.ask(k, state))(jax.random.split(key, pairs))
    centres, eps = asks.chosen.means[:, 0], asks.perturbations[:, 0]
    heavy = jnp.argmax(mix.weights, 0)[None]
    hm = jnp.take_along_axis(mix.means, heavy, 0)[0]
    hs = jnp.take_along_axis(mix.stds, heavy, 0)[0]
    z = hs * jax.random.normal(key, eps.shape)
    mean_f = lambda c, e: 0.5 * (rastrigin(c + e) + rastrigin(c - e))  # noqa: E731
    return dict(all=float(mean_f(centres, eps).std()), eps_only=float(mean_f(hm, z).std()),
                choice_only=float(rastrigin(centres).std()),
                m_minus_b=float(state.best_reward - state.baseline))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.studies.minimise_mixture_trace",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dims", type=int, default=200)
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--evaluations", type=int, default=200_000)
    p.add_argument("--points", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maximise", action="store_true")
    p.add_argument("--noise", action="store_true")
    p.add_argument("--options", default="{}",
                   help="JSON of extra SysMPGPE options (and bound_means, prune)")
    args = p.parse_args(argv)
    options = json.loads(args.options)
    sign = 1.0 if args.maximise else -1.0
    strategy = build(options, args.dims)
    stats, states = trace(strategy, args.runs, args.evaluations // 2, args.points, sign, args.seed)
    print(f"{strategy!r} {options} {'maximise' if args.maximise else 'minimise'}, "
          f"{args.runs} runs, seed {args.seed}")
    print("evaluations " + " ".join(f"{k:>10}" for k in stats))
    for i in range(args.points):
        evals = (i + 1) * args.evaluations // args.points
        print(f"{evals:11d} " + " ".join(f"{np.median(v[:, i]):10.4g}" for v in stats.values()))
    print("final best per run:", np.round(stats["best"][:, -1], 2).tolist())
    if args.noise:
        for i in range(1, args.points, max(1, args.points // 5)):
            one = jax.tree.map(lambda x: jnp.asarray(x[0, i]), states)
            print(f"noise at {(i + 1) * args.evaluations // args.points}:",
                  pair_noise(strategy, one, jax.random.key(i)))


if __name__ == "__main__":
    main()
