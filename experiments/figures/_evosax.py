"""Optional comparison curves from evosax's PGPE and SNES for Figs. 3/4 (``--compare``).

evosax is not a dependency of jpgpe: ``pip install jpgpe[compare]``. This module imports
it only when :func:`run` is called. evosax minimises fitness, jpgpe maximises reward; the
curves returned here are in the fitness function's own units, like ``jpgpe.optimize``'s.

Written against the evosax 0.2 interface (``Strategy(population_size, solution)``,
``default_params``, ``init(key, mean, params)``, ``ask(key, state, params)``,
``tell(key, population, fitness, state, params)``).
"""
from __future__ import annotations

from experiments.lib import records


def _one_run(strategy, params, fitness_fn, n: int, box, per_chunk: int, log_points: int,
             sign: float):
    """``key -> (best_so_far, center, mean fitness)`` at each of ``log_points`` points."""
    import jax
    import jax.numpy as jnp

    def one_run(key):
        key, k_init, k_mean = jax.random.split(key, 3)
        mean = jax.random.uniform(k_mean, (n,), minval=box[0], maxval=box[1])
        state = strategy.init(k_init, mean, params)

        def generation(carry, _):
            state, key, best = carry
            key, k_ask, k_tell = jax.random.split(key, 3)
            pop, state = strategy.ask(k_ask, state, params)
            f = fitness_fn(pop)
            state, _ = strategy.tell(k_tell, pop, sign * f, state, params)
            best = jnp.maximum(best, jnp.max(-sign * f))  # in "larger is better" units
            return (state, key, best), jnp.mean(f)

        def chunk(carry, _):
            carry, means = jax.lax.scan(generation, carry, None, length=per_chunk)
            center = fitness_fn(carry[0].mean[None])[0]
            return carry, (-sign * carry[2], center, jnp.mean(means))

        init = (state, key, jnp.asarray(-jnp.inf))
        _, (best, center, mean_f) = jax.lax.scan(chunk, init, None, length=log_points)
        return best, center, mean_f

    return one_run


def run(which: str, n: int, fitness_fn, key, *, runs: int, evaluations: int, population: int,
        maximize: bool, log_points: int, box=(-5.12, 5.12), std_init: float | None = 2.5):
    """Run evosax's ``which`` ("PGPE" or "SNES"): ``runs`` vmapped runs, curves at log points.

    Returns ``(curves, info)``: curves like :func:`experiments.lib.runs.curves_of` returns
    (``evaluations``, ``best_so_far``, ``center_reward``, ``mean_reward``, ``best_reward``),
    info a dict describing the strategy. The initial mean is uniform in ``box``;
    ``std_init`` replaces evosax's default initial standard deviation (None keeps it).
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    try:
        from evosax.algorithms import PGPE, SNES
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("--compare needs evosax >= 0.2: pip install jpgpe[compare]") from e

    strategy = {"PGPE": PGPE, "SNES": SNES}[which](population_size=population,
                                                   solution=jnp.zeros(n))
    params = strategy.default_params
    if std_init is not None:
        params = params.replace(std_init=float(std_init))
    generations = max(1, evaluations // population)
    log_points = max(1, min(log_points, generations))
    per_chunk = generations // log_points
    generations = per_chunk * log_points
    sign = -1.0 if maximize else 1.0  # evosax minimises sign * f
    one_run = _one_run(strategy, params, fitness_fn, n, box, per_chunk, log_points, sign)
    best, center, mean_f = jax.jit(jax.vmap(one_run))(jax.random.split(key, runs))
    best = np.asarray(best)
    curves = {"evaluations": np.arange(1, log_points + 1) * per_chunk * population,
              "best_so_far": best, "center_reward": np.asarray(center),
              "mean_reward": np.asarray(mean_f), "best_reward": best[:, -1]}
    info = {"strategy": f"evosax.{which}(population_size={population}, std_init={std_init})",
            "population_size": population, "generations": generations,
            "note": "evosax defaults (fitness shaping, optimiser) unchanged but std_init",
            "evosax_version": records.version_of("evosax")}
    return curves, info
