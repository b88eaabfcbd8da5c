"""Warm starts: runs that continue from the :class:`OptimizeResult` of an earlier call."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .results import OptimizeResult
from .steps import Carry


def check(result, strategy, num_runs: int, maximize: bool) -> None:
    """Raise unless ``result`` can continue: an OptimizeResult of this strategy's
    configuration, with ``num_runs`` runs and the same direction of optimisation."""
    if not isinstance(result, OptimizeResult):
        raise TypeError("warm_start must be the OptimizeResult of an earlier optimize call, "
                        f"got {type(result).__name__}")
    if result.strategy != repr(strategy):
        raise ValueError(f"warm_start comes from {result.strategy}, this call runs "
                         f"{strategy!r}")
    if result.best_reward.shape != (num_runs,):
        raise ValueError(f"warm_start has {result.best_reward.shape[0]} runs, this call "
                         f"num_runs={num_runs}")
    if result.maximize != bool(maximize):
        raise ValueError(f"warm_start was run with maximize={result.maximize}, this call has "
                         f"maximize={bool(maximize)}")


def carry_from(result: OptimizeResult, sign: float, dtype) -> Carry:
    """The carry at the end of ``result``: states, keys, best values, fitness state."""
    return Carry(
        state=result.final_state,
        key=jnp.asarray(result.final_key),
        best_reward=jnp.asarray(sign * result.best_reward, dtype),
        best_params=jnp.asarray(result.best_params, dtype),
        num_nonfinite=jnp.asarray(result.num_nonfinite, jnp.int32),
        fitness_state=result.final_fitness_state,
    )


def evaluations_done(result) -> int:
    """Evaluations per run done before this call (0 without a warm start)."""
    return 0 if result is None else int(result.evaluations[-1])
