"""``optimize``'s logged curves while it runs, and the :class:`OptimizeResult` it returns."""
from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

#: the per-run curves ``optimize`` logs at every point
CURVES = ("mean_reward", "center_reward", "best_so_far")


class OptimizeResult(NamedTuple):
    """What :func:`jpgpe.optimize` returns. Rewards are in the fitness function's own units.

    Attributes:
      best_reward: ``(R,)`` best sample value per run (the lowest when minimising).
      best_params: ``(R, n)`` the sample that achieved it.
      evaluations: ``(L,)`` evaluations per run done at each logged point.
      mean_reward: ``(R, L)`` mean (finite) sample value over the updates since the last point.
      best_so_far: ``(R, L)`` best sample value so far.
      center_reward: ``(R, L)`` value of ``strategy.center(state)`` at each point (these
        extra evaluations are not counted in the budget).
      num_nonfinite: ``(R,)`` NaN/inf values returned by the fitness function.
      final_state: the strategy states, batched over runs (leading axis R).
      final_key: ``(R, 2)`` the runs' PRNG keys after the last update.
      strategy: ``repr`` of the strategy (its static configuration).
      hyperparams: the hyperparameter NamedTuple used, each leaf ``(R,)`` (one per run).
    """

    best_reward: np.ndarray
    best_params: np.ndarray
    evaluations: np.ndarray
    mean_reward: np.ndarray
    best_so_far: np.ndarray
    center_reward: np.ndarray
    num_nonfinite: np.ndarray
    final_state: Any
    final_key: np.ndarray
    strategy: str
    hyperparams: Any


def empty_logs(num_runs: int, num_points: int) -> dict[str, np.ndarray]:
    """NaN-filled ``(R, L)`` buffers, one per curve of :data:`CURVES`."""
    return {name: np.full((num_runs, num_points), np.nan) for name in CURVES}


def record(logs: dict, point: int, sign: float, means, center_values, best_rewards) -> None:
    """Write log point ``point`` (rewards turned back into fitness units by ``sign``)."""
    logs["mean_reward"][:, point] = sign * np.asarray(means)
    logs["center_reward"][:, point] = sign * np.asarray(center_values)
    logs["best_so_far"][:, point] = sign * np.asarray(best_rewards)


def make_result(carry, logs: dict, evaluations: np.ndarray, sign: float, strategy,
                hyperparams) -> OptimizeResult:
    """The :class:`OptimizeResult` of the final carry and the logged curves."""
    return OptimizeResult(
        best_reward=sign * np.asarray(carry.best_reward),
        best_params=np.asarray(carry.best_params),
        evaluations=evaluations,
        mean_reward=logs["mean_reward"],
        best_so_far=logs["best_so_far"],
        center_reward=logs["center_reward"],
        num_nonfinite=np.asarray(carry.num_nonfinite),
        final_state=carry.state,
        final_key=np.asarray(carry.key),
        strategy=repr(strategy),
        hyperparams=hyperparams,
    )
