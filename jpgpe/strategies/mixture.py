"""What every PGPE-family strategy shares: options, hyperparameters, state, init, centre.

The family is one search distribution (an independent mixture of K Gaussians per
parameter, :mod:`jpgpe.distributions`; K = 1 is PGPE's Gaussian) with one of two
estimators, each in its own module and chosen by the class:

==============  ==========  ====================================  ===============
strategy        components  estimator                             module
==============  ==========  ====================================  ===============
PGPE            K = 1       symmetric pairs                       ``symmetric``
SyS-MPGPE       K = 10      symmetric pairs, chosen component     ``symmetric``
MPGPE           K = 10      baseline samples, exact l_ik (Eq. 11) ``baseline``
==============  ==========  ====================================  ===============

An update turns the rewards into a gradient estimate ĝ for (π, μ, σ) (the estimator's
module) and applies it with :mod:`jpgpe.updates`: the paper's plain step Δ = α ĝ with
α_π, α_μ, α_σ, then π projected back onto the simplex and σ kept positive and finite.
Every option's evidence: ``docs/ALGORITHMS.md``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import distributions as dist
from .. import updates, validation
from .. import normalization as norm
from ..distributions import Mixture
from ..strategy import Strategy

Array = jax.Array

#: the baseline's moving-average decay, b ← 0.9 b + 0.1 r̄ (the original author's PGPE)
BASELINE_DECAY = 0.9


class MixtureHyperparams(NamedTuple):
    """Numeric (traceable, vmappable) hyperparameters of the PGPE family.

    Attributes:
      lr_mu, lr_sigma, lr_pi: step sizes α_μ, α_σ, α_π (> 0).
      max_reward: the known maximum reward m of Sec. II-G, or NaN to use the best seen.
      min_factor: floor of the normalised σ/π reward factor (the original author's code
        clips it at −1); −inf disables the floor.
    """

    lr_mu: Any
    lr_sigma: Any
    lr_pi: Any
    max_reward: Any
    min_factor: Any


class MixtureState(NamedTuple):
    """State of a PGPE-family strategy (a pytree).

    Attributes:
      mixture: the search distribution, ``(K, n)`` leaves.
      baseline: moving-average reward baseline b (scalar).
      best_reward: the best reward seen so far, behind m (scalar; −inf before the first update).
      num_updates: updates done (int scalar).
      hyperparams: the :class:`MixtureHyperparams` in force.
    """

    mixture: Mixture
    baseline: Array
    best_reward: Array
    num_updates: Array
    hyperparams: MixtureHyperparams


@dataclasses.dataclass(frozen=True, repr=False)
class MixturePGPE(Strategy):
    """The options and verbs the PGPE family shares (use :class:`jpgpe.PGPE`,
    :class:`jpgpe.SysMPGPE` or :class:`jpgpe.MPGPE`).

    Args:
      num_params: n, the length of the parameter vector.
      init_interval: ``(low, high)``; the initial mixture is near uniform over it.
      num_components: K (1 = PGPE's Gaussian).
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      max_reward: known maximum reward m (None: the best reward seen so far).
      min_factor: floor of the normalised σ/π factor; −inf: no floor. None: the
        estimator's default (no floor with symmetric pairs, −1 with baseline samples,
        whose one factor per sample also drives the μ step).
      sigma_positive_only: update σ only from samples whose factor is > 0, as the original
        author's code does.
      init_std: initial σ of every component: None (the near-uniform default), a number,
        or ``"interval"``: (high − low)/√12, the σ of the uniform distribution on the
        interval, so that every component spans the whole interval.
    """

    Hyperparams: ClassVar[type] = MixtureHyperparams
    #: the floor of the σ/π factor that ``min_factor=None`` stands for
    DEFAULT_MIN_FACTOR: ClassVar[float] = -math.inf

    num_params: int
    init_interval: tuple[float, float] = (-1.0, 1.0)
    _: dataclasses.KW_ONLY
    num_components: int = 10
    lr_mu: float = 0.2
    lr_sigma: float = 0.2
    lr_pi: float = 0.1
    max_reward: float | None = None
    min_factor: float | None = None
    sigma_positive_only: bool = True
    init_std: float | str | None = None

    def __post_init__(self):
        self._check_base_fields()
        self._set("num_components", validation.positive_int("num_components", self.num_components))
        for name in ("lr_mu", "lr_sigma", "lr_pi"):
            self._set(name, validation.scalar(name, getattr(self, name)))
        if self.max_reward is not None:
            self._set("max_reward", validation.scalar("max_reward", self.max_reward))
        if self.min_factor is not None:
            self._set("min_factor", validation.scalar("min_factor", self.min_factor))
        self._set("sigma_positive_only", _flag("sigma_positive_only", self.sigma_positive_only))
        self._set("init_std", _init_std(self.init_std))
        self._check_draws()
        self.check_hyperparams(self.default_hyperparams())

    def _check_draws(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    # -- hyperparameters ------------------------------------------------------------------
    def default_hyperparams(self) -> MixtureHyperparams:
        return MixtureHyperparams(
            lr_mu=self.lr_mu, lr_sigma=self.lr_sigma, lr_pi=self.lr_pi,
            max_reward=math.nan if self.max_reward is None else self.max_reward,
            min_factor=self.DEFAULT_MIN_FACTOR if self.min_factor is None else self.min_factor)

    def _check_hyperparam_values(self, hp: MixtureHyperparams) -> None:
        validation.positive("lr_mu", hp.lr_mu)
        validation.positive("lr_sigma", hp.lr_sigma)
        validation.positive("lr_pi", hp.lr_pi)
        if np.any(np.isinf(validation.as_numbers("max_reward", hp.max_reward))):
            raise ValueError(f"max_reward must be finite (or None/NaN for 'best seen'), got {hp.max_reward!r}")
        validation.as_numbers("min_factor", hp.min_factor)

    @property
    def initial_std(self) -> float | None:
        """σ of every initial component: None (the near-uniform default) or a number."""
        if self.init_std == "interval":
            low, high = self.init_interval
            return (high - low) / 12**0.5
        return self.init_std

    # -- init and centre ------------------------------------------------------------------
    def init(self, key: Array, hyperparams: MixtureHyperparams | None = None, mean=None) -> MixtureState:
        """A fresh state: the near-uniform mixture over ``init_interval``.

        Args:
          key: PRNG key.
          hyperparams: a :class:`MixtureHyperparams` (default: the constructor's values).
          mean: optional ``(num_params,)`` starting point: the whole initial mixture is
            shifted so that its mean is ``mean`` instead of the interval's center.
        """
        hp = self._hyperparams_or_default(hyperparams)
        low, high = self.init_interval
        mixture = dist.uniform_mixture(
            key, self.num_params, self.num_components, low, high, self.initial_std, hp.lr_mu.dtype
        )
        if mean is not None:
            mean = self._check_vector("mean", mean).astype(mixture.means.dtype)
            shift = mean - (0.5 * (low + high) if self.num_components > 1 else mixture.means[0])
            mixture = mixture._replace(means=mixture.means + shift)
        dtype = mixture.means.dtype
        return MixtureState(
            mixture=mixture,
            baseline=jnp.zeros((), dtype),
            best_reward=jnp.full((), -jnp.inf, dtype),
            num_updates=jnp.zeros((), jnp.int32),
            hyperparams=hp,
        )

    def center(self, state: MixtureState) -> Array:
        """The mean of each parameter's heaviest component, ``(num_params,)``; for a batch
        of states (leading axes, e.g. ``OptimizeResult.final_state``) one per state."""
        if state.mixture.means.ndim > 2:
            return jax.vmap(self.center)(state)
        return dist.center(state.mixture)

    # -- what both estimators share -------------------------------------------------------
    def _check_mixture(self, mixture: Mixture) -> None:
        if mixture.means.shape != (self.num_components, self.num_params):
            raise ValueError(
                f"state's mixture has shape {mixture.means.shape}, this strategy expects "
                f"({self.num_components}, {self.num_params}) (num_components, num_params)"
            )

    @staticmethod
    def _step_sizes(hp: MixtureHyperparams) -> dict:
        return {"means": hp.lr_mu, "stds": hp.lr_sigma, "weights": hp.lr_pi}

    @staticmethod
    def _reward_statistics(state: MixtureState, batch: norm.Batch):
        """``(best reward seen, m of Sec. II-G, baseline b for this update)``.

        The first update has no history: its baseline is this batch's mean, so its σ/π
        factors are zero while its μ step (which needs no baseline) is taken. The best
        reward includes this batch, so m >= every reward of the update.
        """
        baseline = jnp.where(state.num_updates == 0, batch.mean, state.baseline)
        best = jnp.maximum(state.best_reward, batch.max)
        return best, norm.reference_maximum(state.hyperparams.max_reward, best), baseline

    @staticmethod
    def _next_state(state: MixtureState, mixture, batch: norm.Batch, baseline,
                    best) -> MixtureState:
        """The state after an update; where no reward of ``batch`` was finite the scalars
        stay (the caller guards the mixture)."""
        decay = jnp.asarray(BASELINE_DECAY, baseline.dtype)
        fresh = dict(baseline=norm.moving_average(baseline, batch.mean, decay),
                     best_reward=best, num_updates=state.num_updates + 1)
        old = dict(baseline=state.baseline, best_reward=state.best_reward,
                   num_updates=state.num_updates)
        return state._replace(mixture=mixture,
                              **updates.tree_select(batch.any_finite, fresh, old))

    def _spread_factor(self, factor):
        return jnp.where(factor > 0, factor, 0.0) if self.sigma_positive_only else factor


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _init_std(init_std):
    """None (the default), a positive number, or ``"interval"``."""
    if isinstance(init_std, str):
        if init_std != "interval":
            raise ValueError(f"init_std must be None, a number > 0 or 'interval', got {init_std!r}")
        return init_std
    if init_std is None:
        return None
    validation.positive("init_std", init_std)
    if np.ndim(init_std) != 0:
        raise TypeError(f"init_std must be None, one number > 0 or 'interval', got shape "
                        f"{np.shape(init_std)}")
    return float(init_std)
