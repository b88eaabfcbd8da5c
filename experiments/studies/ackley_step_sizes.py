"""The constructors' default step sizes against small ones, on a 30-D Ackley function.

SyS-MPGPE (K = 10, one pair per update) minimises Ackley's function (global minimum 0 at
the origin) from the box [-5, 5]^30, 10 runs of 10^5 evaluations, once with the
constructor's defaults (α_μ = α_σ = 0.2, α_π = 0.1) and once with α_μ = α_σ = 0.0125,
α_π = 0.00625. Prints each run's best value and final centre value; nothing is written.
It backs the step-size advice in docs/API.md.

    python -m experiments.studies.ackley_step_sizes
"""
from __future__ import annotations

import argparse

import numpy as np

SETTINGS = {"defaults (0.2/0.2/0.1)": {},
            "0.0125/0.0125/0.00625": dict(lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625)}


def ackley(x):
    """Ackley's function of each row of ``x`` (minimum 0 at the origin)."""
    import jax.numpy as jnp

    n = x.shape[-1]
    return (-20 * jnp.exp(-0.2 * jnp.sqrt(jnp.sum(x ** 2, -1) / n))
            - jnp.exp(jnp.sum(jnp.cos(2 * jnp.pi * x), -1) / n) + 20 + jnp.e)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--evals", type=int, default=100_000)
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import jax

    import jpgpe
    from experiments import paper

    rows = {}
    for name, rates in SETTINGS.items():
        s = jpgpe.SysMPGPE(30, (-5.0, 5.0), min_factor=paper.PAPER_MIN_FACTOR, **rates)
        r = jpgpe.optimize(s, ackley, jax.random.key(args.seed), num_evaluations=args.evals,
                           num_runs=args.runs, maximize=False, progress=False)
        rows[name] = r
        print(f"{name:24s} best {np.round(r.best_reward, 3)}  centre "
              f"{np.round(r.center_reward[:, -1], 3)}")
    return rows


if __name__ == "__main__":
    main()
