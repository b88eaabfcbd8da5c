"""The adaptive π step: α_π adapted per run from the agreement of successive π steps.

:func:`adaptive_pi` wraps a mixture strategy (SysMPGPE or MPGPE with K ≥ 2 components,
optionally chained with :mod:`jpgpe.transforms`). Each run starts at α_π = α_σ; after every
update, with Δπ_t the realised change of all K·n weights (after the step's floor and
renormalisation, and any transforms) and c_t the cosine of Δπ_t and Δπ_{t−1} (0 where either
is zero, so the first update leaves α_π as it is; a step no weight of which moved by more
than 8 machine epsilons counts as zero),

    α_π ← clip(α_π · exp(β c_t), α_σ/100, min(100 α_σ, 1)),    β = 0.01.

It is a multiplicative hypergradient (delta-bar-delta) step on α_π: α_π grows while
successive π steps agree and shrinks while they oppose, as in Jacobs (1988), "Increased
rates of convergence through learning rate adaptation", and Baydin et al. (2018), "Online
learning rate adaptation with hypergradient descent". Its registered claim failed
(``docs/research/adaptive_pi.md``); it is in no default.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .distributions import Mixture
from .strategies.mixture import MixtureHyperparams, MixturePGPE
from .strategy import Strategy, Wrapper
from .transforms import Transformed
from .updates import tree_select

Array = jax.Array

#: β, the step of log α_π per unit cosine of successive π steps
META_STEP = 0.01
#: α_π stays within these multiples of α_σ
RATIO_BOUNDS = (0.01, 100.0)
#: α_π never exceeds this (a π factor is at most 1: no step beyond the simplex)
MAX_LR_PI = 1.0
#: a π step whose largest change is at most this many machine epsilons counts as zero
ROUNDING = 8


class AdaptiveState(NamedTuple):
    """A :class:`~jpgpe.MixtureState` with the previous π step.

    Attributes:
      mixture, baseline, best_reward, num_updates: as in :class:`~jpgpe.MixtureState`.
      hyperparams: the :class:`~jpgpe.MixtureHyperparams` in force; ``lr_pi`` is the
        adapted α_π.
      last_pi_step: Δπ of the previous update, ``(K, n)`` (zeros before the first).
    """

    mixture: Mixture
    baseline: Array
    best_reward: Array
    num_updates: Array
    hyperparams: MixtureHyperparams
    last_pi_step: Array


def moved(step) -> Array:
    """Whether a π step is more than rounding: some weight changed by more than
    :data:`ROUNDING` machine epsilons (renormalising unchanged weights moves them by about
    one, e.g. in an update whose rewards are all equal)."""
    return jnp.max(jnp.abs(step)) > ROUNDING * jnp.finfo(step.dtype).eps


def next_lr_pi(lr_pi, lr_sigma, last_step, step):
    """α_π after a π step ``step`` that followed ``last_step`` (both ``(K, n)``); a step of
    rounding size (:func:`moved`) counts as zero."""
    norm_last, norm_step = jnp.linalg.norm(last_step), jnp.linalg.norm(step)
    both = moved(last_step) & moved(step)
    cosine = jnp.where(both, jnp.sum(last_step * step) / jnp.where(both, norm_last, 1.0)
                       / jnp.where(both, norm_step, 1.0), 0.0)
    low, high = RATIO_BOUNDS
    return jnp.clip(lr_pi * jnp.exp(META_STEP * cosine), lr_sigma * low,
                    jnp.minimum(lr_sigma * high, MAX_LR_PI))


@dataclasses.dataclass(frozen=True, repr=False)
class AdaptivePi(Wrapper):
    """``inner`` with α_π adapted per run (module docstring). The state is an
    :class:`AdaptiveState`; ``state.hyperparams.lr_pi`` is the α_π in force. ``init`` sets it
    to the hyperparameters' ``lr_sigma`` whatever their ``lr_pi``: the inner strategy's
    ``lr_pi`` is not used."""

    def __post_init__(self):
        _check_inner(self.inner)

    def default_hyperparams(self) -> MixtureHyperparams:
        """The inner strategy's, with ``lr_pi = lr_sigma`` (the rule's start)."""
        return _start(self.inner.default_hyperparams())

    def check_hyperparams(self, hyperparams) -> None:
        """The inner strategy's checks (on ``lr_pi = lr_sigma``), and ``lr_sigma <= 100``."""
        hyperparams = _start(hyperparams)
        self.inner.check_hyperparams(hyperparams)
        if isinstance(hyperparams.lr_sigma, jax.core.Tracer):
            return
        limit = MAX_LR_PI / RATIO_BOUNDS[0]
        if np.any(np.asarray(hyperparams.lr_sigma) > limit):
            raise ValueError(f"adaptive_pi needs lr_sigma <= {limit:g} "
                             f"(α_π's bounds [lr_sigma·{RATIO_BOUNDS[0]:g}, min(lr_sigma·"
                             f"{RATIO_BOUNDS[1]:g}, {MAX_LR_PI:g})] are empty above it), got "
                             f"{hyperparams.lr_sigma!r}")

    def init(self, key: Array, hyperparams=None, mean=None) -> AdaptiveState:
        """The inner strategy's state with α_π = α_σ and no previous π step."""
        hp = self.default_hyperparams() if hyperparams is None else hyperparams
        self.check_hyperparams(hp)
        state = self.inner.init(key, _start(hp), mean)
        return AdaptiveState(**state._asdict(), last_pi_step=jnp.zeros_like(state.mixture.weights))

    def _guarded_tell(self, state: AdaptiveState, ask_state, batch) -> AdaptiveState:
        """The inner update with the α_π in force, then α_π adapted from its π step; where
        no reward of ``batch`` was finite the whole state stays."""
        new = self.inner._guarded_tell(state, ask_state, batch)
        step = new.mixture.weights - state.mixture.weights
        hp = new.hyperparams
        lr_pi = next_lr_pi(hp.lr_pi, hp.lr_sigma, state.last_pi_step, step)
        adapted = new._replace(hyperparams=hp._replace(lr_pi=lr_pi), last_pi_step=step)
        return tree_select(batch.any_finite, adapted, state)


def adaptive_pi(strategy: Strategy) -> AdaptivePi:
    """``strategy`` (SysMPGPE or MPGPE with K ≥ 2, optionally chained with transforms) with
    its π step size adapted per run (:mod:`jpgpe.adaptive`)."""
    return AdaptivePi(strategy)


def _start(hp):
    """``hp`` with ``lr_pi = lr_sigma`` (anything else is returned for the checks to refuse)."""
    return hp._replace(lr_pi=hp.lr_sigma) if isinstance(hp, MixtureHyperparams) else hp


def _check_inner(inner) -> None:
    allowed = ("adaptive_pi wraps a mixture strategy with K >= 2 components (jpgpe.SysMPGPE "
               "or jpgpe.MPGPE, optionally in jpgpe.transforms.chain)")
    if isinstance(inner, AdaptivePi):
        raise ValueError(f"{allowed}; this one adapts α_π already: {inner!r}")
    base = inner.inner if isinstance(inner, Transformed) else inner
    if not isinstance(base, MixturePGPE):
        raise TypeError(f"{allowed}, got {type(base).__name__}")
    if base.num_components < 2:
        raise ValueError(f"{allowed}: K = 1 has no mixture weights to step, got "
                         f"{type(base).__name__} with num_components={base.num_components}")
