"""Post-step transforms of the mixture, composed after a PGPE-family strategy's update.

A transform is a frozen dataclass with one pure method, ``apply(mixture, strategy)``, that
returns the mixture after the step; :func:`chain` wraps a strategy so that its ``tell``
applies the transforms in order::

    strategy = jpgpe.transforms.chain(jpgpe.SysMPGPE(200, (-5.12, 5.12), init_std="interval",
                                                     sigma_positive_only=False),
                                      jpgpe.transforms.bound_means(),
                                      jpgpe.transforms.prune(0.08))

The wrapped strategy is itself a :class:`~jpgpe.strategy.Strategy` (same population, state
and ask), so ``optimize``, checkpoints and sweeps take it unchanged. Their evidence: the
minimising study, ``docs/research/minimise_mixture.md``.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp

from . import validation
from .distributions import Mixture
from .updates import tree_select
from .strategy import Strategy, Wrapper


@dataclasses.dataclass(frozen=True)
class Prune:
    """π_ik below ``threshold`` set to 0, except each parameter's heaviest component, and
    every column renormalised: a pruned component is never drawn again, its mass goes to
    the survivors. (The next step's floor lifts it to ``updates.MIN_WEIGHT`` before this
    transform sets it to 0 again.)"""

    threshold: float

    def __post_init__(self):
        validation.in_unit_interval("threshold", self.threshold)
        object.__setattr__(self, "threshold", float(self.threshold))

    def apply(self, mixture: Mixture, strategy) -> Mixture:
        w = mixture.weights
        keep = (w >= self.threshold) | (w == w.max(-2, keepdims=True))
        w = jnp.where(keep, w, 0.0)
        return mixture._replace(weights=w / w.sum(-2, keepdims=True))


@dataclasses.dataclass(frozen=True)
class BoundMeans:
    """Every component mean clipped into ``(low, high)``; None: the strategy's
    ``init_interval``. For tasks whose search space is that box (e.g. Rastrigin)."""

    low: float | None = None
    high: float | None = None

    def apply(self, mixture: Mixture, strategy) -> Mixture:
        low, high = strategy.init_interval
        low = low if self.low is None else self.low
        high = high if self.high is None else self.high
        return mixture._replace(means=jnp.clip(mixture.means, low, high))


def prune(threshold: float) -> Prune:
    """The :class:`Prune` transform (``threshold`` in [0, 1); 0 prunes nothing)."""
    return Prune(threshold)


def bound_means(low: float | None = None, high: float | None = None) -> BoundMeans:
    """The :class:`BoundMeans` transform (default bounds: the strategy's ``init_interval``)."""
    if low is not None and high is not None:
        validation.interval("bounds", (low, high))
    return BoundMeans(low, high)


@dataclasses.dataclass(frozen=True, repr=False)
class Transformed(Wrapper):
    """``inner`` with ``transforms`` applied to its mixture after every ``tell``."""

    transforms: tuple[Any, ...]

    def __post_init__(self):
        if not hasattr(self.inner, "num_components"):
            raise TypeError("transforms apply to a PGPE-family strategy (PGPE, SysMPGPE, "
                            f"MPGPE), got {type(self.inner).__name__}")
        for t in self.transforms:
            if not callable(getattr(t, "apply", None)):
                raise TypeError(f"a transform needs an apply(mixture, strategy) method, got {t!r}")
        object.__setattr__(self, "transforms", tuple(self.transforms))

    def _guarded_tell(self, state, ask_state, batch):
        """The inner update, then each transform on the new mixture (where a reward was
        finite; otherwise the state stays, as in every ``tell``)."""
        new = self.inner._guarded_tell(state, ask_state, batch)
        mixture = new.mixture
        for t in self.transforms:
            mixture = t.apply(mixture, self.inner)
        return new._replace(mixture=tree_select(batch.any_finite, mixture, new.mixture))


def chain(strategy: Strategy, *transforms) -> Strategy:
    """``strategy`` with ``transforms`` applied in order after every update (inside an
    :func:`~jpgpe.adaptive.adaptive_pi`, whose rule then sees the transformed π)."""
    from .adaptive import AdaptivePi  # noqa: PLC0415 - jpgpe.adaptive imports this module
    if isinstance(strategy, AdaptivePi):
        return AdaptivePi(chain(strategy.inner, *transforms))
    if isinstance(strategy, Transformed):
        return Transformed(strategy.inner, strategy.transforms + tuple(transforms))
    return Transformed(strategy, tuple(transforms))
