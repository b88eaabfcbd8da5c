"""Eager checks of ``optimize``'s arguments, before anything is traced or run."""
from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import validation
from ..strategy import Strategy


def check_strategy(strategy) -> Strategy:
    if not isinstance(strategy, Strategy):
        raise TypeError("strategy must be a jpgpe strategy (PGPE, MPGPE, SysMPGPE, ES), "
                        f"got {type(strategy).__name__}")
    return strategy


def check_budget(strategy: Strategy, num_evaluations) -> int:
    """``num_evaluations`` as an int of at least one update's population."""
    num_evaluations = validation.positive_int("num_evaluations", num_evaluations)
    pop = strategy.population_size
    if num_evaluations < pop:
        raise ValueError(
            f"num_evaluations={num_evaluations} is less than one update of "
            f"{type(strategy).__name__} ({pop} evaluations); allowed: num_evaluations >= {pop}"
        )
    return num_evaluations


def per_run_hyperparams(strategy: Strategy, hyperparams, num_runs: int):
    """The hyperparameter NamedTuple with every leaf a float64 ``(num_runs,)`` array."""
    if hyperparams is None:
        hyperparams = strategy.default_hyperparams()
    strategy.check_hyperparams(hyperparams)
    out = []
    for name, value in zip(hyperparams._fields, hyperparams):
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full((num_runs,), arr)
        elif arr.shape != (num_runs,):
            raise ValueError(
                f"hyperparameter {name} must be a scalar or have shape (num_runs,) = "
                f"({num_runs},), got {arr.shape}"
            )
        out.append(arr)
    return type(hyperparams)(*out)


def schedule(num_updates: int, num_log_points: int) -> np.ndarray:
    """Updates per logged chunk: ``min(num_log_points, num_updates)`` chunks of ``c`` or
    ``c + 1`` updates (``c = num_updates // chunks``), the longer ones spread evenly, so
    that one compiled chunk serves them all."""
    points = min(num_log_points, num_updates)
    edges = np.arange(points + 1, dtype=np.int64) * num_updates // points
    return np.diff(edges)


def chunk_shape(lengths: np.ndarray) -> tuple[int, bool]:
    """``(base, longer)`` of a :func:`schedule`: the shorter chunk length and whether some
    chunks have one update more (the static arguments of the segment program)."""
    return int(lengths.min()), bool(lengths.max() > lengths.min())


def with_known_optimum(strategy: Strategy, hyperparams, known_optimum, sign: float):
    """``hyperparams`` with ``max_reward = sign * known_optimum`` (per run).

    ``known_optimum`` is in the fitness function's own units: the maximum when maximising,
    the minimum when minimising (the strategy maximises ``sign * fitness``, so its
    ``max_reward`` is ``sign`` times it). None leaves ``hyperparams`` as they are.
    """
    if known_optimum is None:
        return hyperparams
    if "max_reward" not in hyperparams._fields:
        raise ValueError(f"known_optimum needs a strategy with reward normalisation "
                         f"(max_reward); {type(strategy).__name__} has none")
    if not np.all(np.isnan(hyperparams.max_reward)):
        raise ValueError("give the known optimum once: known_optimum= (in fitness units) or "
                         "the strategy's max_reward (in its maximised reward units), not both")
    value = np.broadcast_to(np.asarray(known_optimum, np.float64), hyperparams.max_reward.shape)
    if not np.all(np.isfinite(value)):
        raise ValueError(f"known_optimum must be finite, got {known_optimum!r}")
    return hyperparams._replace(max_reward=sign * value)
