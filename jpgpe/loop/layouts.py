"""Where the arrays of ``optimize`` live on the local devices (``optimize(shard=...)``).

* ``None``: one device, XLA places everything.
* ``"runs"``: the run axis of the carry is split over a one-axis device mesh; each device
  does whole runs, so the states and sample values are bit-identical to one device (the
  logged ``center_reward`` may differ in the last bit: XLA compiles the one-row center
  evaluation differently for a smaller batch of runs).
* ``"pairs"``: the carry is replicated and every update's samples are split: the
  population, its rewards and the ask-state leaves along the sample axes that the strategy
  declares (:meth:`jpgpe.strategy.Strategy.sample_axes`, ``ask_state_axes``). The fitness
  evaluations of one update run in parallel; the sums over samples in ``tell`` become
  cross-device reductions (equal to one device up to float rounding).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..strategy import Strategy

#: the values of ``optimize(shard=...)`` besides None
SHARD_LAYOUTS = ("runs", "pairs")


class Layout(NamedTuple):
    """A checked layout: where the carry lives, and one update's samples.

    ``place_ask(population, ask_state)`` and ``place_values(values)`` are called inside the
    compiled update (on one run's arrays, inside ``vmap``); ``splits_samples``: whether they
    split each update's samples over devices.
    """

    place_carry: Callable
    place_ask: Callable
    place_values: Callable
    splits_samples: bool = False


def _identity(tree):
    return tree


def _identity_ask(population, ask_state):
    return population, ask_state


def check_layout(shard, strategy: Strategy, num_runs: int, num_devices: int) -> None:
    """Raise if ``shard`` is unknown or the sizes do not divide over ``num_devices``."""
    if shard is None:
        return
    if shard not in SHARD_LAYOUTS:
        raise ValueError(f"shard must be None, 'runs' or 'pairs', got {shard!r}")
    if shard == "runs" and num_runs % num_devices:
        raise ValueError(f"shard='runs' needs num_runs divisible by the {num_devices} local "
                         f"devices, got {num_runs}")
    if shard == "pairs":
        for axis, size in strategy.sample_axes().items():
            if size % num_devices:
                raise ValueError(
                    f"shard='pairs' needs the {axis} axis divisible by the {num_devices} "
                    f"local devices, got {size} per update; use a multiple of "
                    f"{num_devices}, or shard='runs' or None")


def make_layout(shard, strategy: Strategy, num_runs: int, devices=None) -> Layout:
    """The :class:`Layout` for ``shard`` over ``devices`` (default: the local devices)."""
    devices = jax.local_devices() if devices is None else devices
    check_layout(shard, strategy, num_runs, len(devices))
    if shard is None:
        return Layout(_identity, _identity_ask, _identity)
    mesh = Mesh(np.array(devices), (shard,))
    carry_spec = PartitionSpec("runs") if shard == "runs" else PartitionSpec()
    place_carry = lambda tree: jax.device_put(tree, NamedSharding(mesh, carry_spec))  # noqa: E731
    if shard == "runs" or len(devices) == 1:
        return Layout(place_carry, _identity_ask, _identity)
    split = NamedSharding(mesh, PartitionSpec("pairs"))
    constrain = lambda x: jax.lax.with_sharding_constraint(x, split)  # noqa: E731
    return Layout(place_carry, _split_ask(strategy, constrain), constrain, True)


def _split_ask(strategy: Strategy, constrain: Callable) -> Callable:
    """Split the population and the ask-state leaves that the strategy marks as per-sample.

    The run axis that ``vmap`` adds stays unsplit.
    """
    def place(population, ask_state):
        leaves, treedef = jax.tree.flatten(ask_state)
        axes = jax.tree.leaves(strategy.ask_state_axes(ask_state), is_leaf=lambda a: a is None)
        if len(axes) != len(leaves):
            raise ValueError(f"{type(strategy).__name__}.ask_state_axes must give one axis "
                             f"name (or None) per ask-state leaf")
        leaves = [x if axis is None else constrain(x) for x, axis in zip(leaves, axes)]
        return constrain(population), jax.tree.unflatten(treedef, leaves)

    return place
