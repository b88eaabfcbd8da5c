"""The one PGPE engine behind PGPE, MPGPE and SyS-MPGPE.

Every PGPE variant of the paper is this engine with two static choices:

==============  ==========  ===============  ======================================
strategy        components  sampling         responsibilities l_ik
==============  ==========  ===============  ======================================
PGPE            K = 1       symmetric        1 (one component)        Sec. II-B, F
PGPE baseline   K = 1       baseline         1                        Sec. II-B, E
MPGPE           K = 10      baseline         exact (Eq. 11)           Sec. II-C, E
SyS-MPGPE       K = 10      symmetric        chosen component = 1     Sec. II-D, F
==============  ==========  ===============  ======================================

An update turns the rewards into a gradient estimate ĝ for (π, μ, σ) (Eq. 12-17), passes
−ĝ through an optax transformation, scales the result by α_π, α_μ, α_σ and adds it; then
π is projected back onto the simplex and σ kept positive and finite.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import distributions as dist
from . import normalization as norm
from . import validation
from .distributions import Mixture
from .optimizers import paper_step
from .strategy import Strategy, keep_unless

Array = jax.Array


class PGPEHyperparams(NamedTuple):
    """Numeric (traceable, vmappable) hyperparameters of the PGPE family.

    Attributes:
      lr_mu, lr_sigma, lr_pi: step sizes α_μ, α_σ, α_π (> 0).
      baseline_decay: b ← decay·b + (1 − decay)·mean reward, in [0, 1).
      max_reward: the known maximum reward m of Sec. II-G, or NaN to use the best seen.
      min_factor: floor of the normalised σ/π reward factor (the original author's code
        clips it at −1); −inf disables the floor.
    """

    lr_mu: Any
    lr_sigma: Any
    lr_pi: Any
    baseline_decay: Any
    max_reward: Any
    min_factor: Any


class PGPEState(NamedTuple):
    """State of a PGPE-family strategy (a pytree).

    Attributes:
      mixture: the search distribution, ``(K, n)`` leaves.
      opt_state: the optax transformation's state over ``{"means", "stds", "weights"}``.
      baseline: moving-average reward baseline b (scalar).
      best_reward: best reward seen so far (scalar; −inf before the first update).
      num_updates: updates done (int scalar).
      hyperparams: the :class:`PGPEHyperparams` in force.
    """

    mixture: Mixture
    opt_state: Any
    baseline: Array
    best_reward: Array
    num_updates: Array
    hyperparams: PGPEHyperparams


class SymmetricAsk(NamedTuple):
    """What ``tell`` needs from a symmetric ``ask``: ``(P, n)`` perturbations, the chosen
    components, and those components' π, μ, σ (a :class:`Mixture` of ``(P, n)`` leaves)."""

    perturbations: Array
    components: Array
    chosen: Mixture


class BaselineAsk(NamedTuple):
    """What ``tell`` needs from a baseline ``ask``: ``(S, n)`` samples and components."""

    samples: Array
    components: Array


class MixturePGPE(Strategy):
    """PGPE with an independent mixture of Gaussians per parameter (the shared engine).

    Prefer the named front-ends :class:`jpgpe.PGPE`, :class:`jpgpe.MPGPE` and
    :class:`jpgpe.SysMPGPE`; this class exposes every switch.

    Args:
      num_params: n, the length of the parameter vector.
      init_interval: ``(low, high)``; the initial mixture is near uniform over it.
      num_components: K (1 = PGPE's Gaussian).
      sampling: ``"symmetric"`` (pairs θ = μ_k ± ε; simplified responsibilities) or
        ``"baseline"`` (single samples compared with the baseline).
      responsibilities: ``"exact"`` (Eq. 11) or ``"simplified"`` (Sec. II-D); symmetric
        sampling requires ``"simplified"``.
      num_samples: samples per update for baseline sampling, symmetric *pairs* per update
        for symmetric sampling (population = 2 × pairs). 1 is the paper's protocol.
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      normalize: reward normalisation of Sec. II-G (Eq. 16, 17).
      max_reward: known maximum reward m (None: best reward seen so far).
      baseline_decay: moving-average decay of the baseline.
      min_factor: floor of the normalised σ/π factor (None: −1 when normalising, else −inf).
      sigma_positive_only: update σ only from samples whose factor is > 0, as the original
        author's code does (this keeps σ > 0 whenever α_σ < 1 with normalisation).
      optimizer: optax transformation for −ĝ (default: the paper's plain step); see
        :mod:`jpgpe.optimizers`.
      init_std: initial σ of every component (None: the near-uniform default).
      min_std, min_weight: floors that keep σ > 0 and π > 0 in floating point.
      dtype: float dtype of the state.
    """

    Hyperparams = PGPEHyperparams

    def __init__(
        self,
        num_params: int,
        init_interval=(-1.0, 1.0),
        *,
        num_components: int = 10,
        sampling: str = "symmetric",
        responsibilities: str | None = None,
        num_samples: int = 1,
        lr_mu: float = 0.2,
        lr_sigma: float = 0.2,
        lr_pi: float = 0.1,
        normalize: bool = True,
        max_reward: float | None = None,
        baseline_decay: float = 0.9,
        min_factor: float | None = None,
        sigma_positive_only: bool = True,
        optimizer: optax.GradientTransformation | None = None,
        init_std: float | None = None,
        min_std: float = 1e-8,
        min_weight: float = 1e-6,
        dtype=None,
    ):
        super().__init__(num_params, init_interval, dtype)
        self.num_components = validation.positive_int("num_components", num_components)
        self.sampling = validation.one_of("sampling", sampling, {"symmetric", "baseline"})
        if responsibilities is None:
            responsibilities = "simplified" if sampling == "symmetric" else "exact"
        self.responsibilities = validation.one_of(
            "responsibilities", responsibilities, {"exact", "simplified"}
        )
        if sampling == "symmetric" and responsibilities == "exact":
            raise ValueError(
                "symmetric sampling needs responsibilities='simplified': the full mixture is "
                "not symmetric about one mean (paper Sec. II-F); use sampling='baseline' for exact"
            )
        self.num_samples = validation.positive_int(
            "num_pairs" if sampling == "symmetric" else "num_samples", num_samples
        )
        self.population_size = self.num_samples * (2 if sampling == "symmetric" else 1)
        self.normalize = bool(normalize)
        self.sigma_positive_only = bool(sigma_positive_only)
        if not isinstance(optimizer, (optax.GradientTransformation, type(None))):
            raise TypeError(
                f"optimizer must be an optax.GradientTransformation (e.g. optax.adam(1.0)), "
                f"got {type(optimizer).__name__}"
            )
        self.optimizer = optimizer if optimizer is not None else paper_step()
        # With the paper's plain (stateless) step, an update that moves one component per
        # parameter (one pair, or K = 1) is applied to those entries only (_sparse_tell).
        self._sparse = (
            optimizer is None
            and sampling == "symmetric"
            and (self.num_components == 1 or self.num_samples == 1)
        )
        if init_std is not None:
            validation.positive("init_std", init_std)
        self.init_std = init_std
        self.min_std = float(validation.positive("min_std", min_std))
        self.min_weight = float(validation.in_unit_interval("min_weight", min_weight))
        if min_factor is None:
            min_factor = -1.0 if normalize else -float("inf")
        hp = PGPEHyperparams(
            lr_mu=lr_mu,
            lr_sigma=lr_sigma,
            lr_pi=lr_pi,
            baseline_decay=baseline_decay,
            max_reward=float("nan") if max_reward is None else max_reward,
            min_factor=min_factor,
        )
        self.check_hyperparams(hp)
        self._default_hyperparams = hp

    def _check_hyperparam_values(self, hp: PGPEHyperparams) -> None:
        validation.positive("lr_mu", hp.lr_mu)
        validation.positive("lr_sigma", hp.lr_sigma)
        validation.positive("lr_pi", hp.lr_pi)
        validation.in_unit_interval("baseline_decay", hp.baseline_decay)

        if np.any(np.isinf(validation._as_numbers("max_reward", hp.max_reward))):
            raise ValueError(f"max_reward must be finite (or None/NaN for 'best seen'), got {hp.max_reward!r}")
        validation._as_numbers("min_factor", hp.min_factor)

    def _describe(self):
        return {
            **super()._describe(),
            "num_components": self.num_components,
            "sampling": self.sampling,
            "responsibilities": self.responsibilities,
            "num_samples": self.num_samples,
            "normalize": self.normalize,
        }

    # -- the three verbs ----------------------------------------------------------------
    def init(self, key: Array, hyperparams: PGPEHyperparams | None = None, mean=None) -> PGPEState:
        """A fresh state: the near-uniform mixture over ``init_interval``.

        Args:
          key: PRNG key.
          hyperparams: a :class:`PGPEHyperparams` (default: the constructor's values).
          mean: optional ``(num_params,)`` starting point: the whole initial mixture is
            shifted so that its mean is ``mean`` instead of the interval's centre.
        """
        hp = self._hyperparams_or_default(hyperparams)
        low, high = self.init_interval
        mixture = dist.uniform_mixture(
            key, self.num_params, self.num_components, low, high, self.init_std, hp.lr_mu.dtype
        )
        if mean is not None:
            mean = self._check_vector("mean", mean).astype(mixture.means.dtype)
            shift = mean - (0.5 * (low + high) if self.num_components > 1 else mixture.means[0])
            mixture = mixture._replace(means=mixture.means + shift)
        dtype = mixture.means.dtype
        return PGPEState(
            mixture=mixture,
            opt_state=self.optimizer.init(self._trainable(mixture)),
            baseline=jnp.zeros((), dtype),
            best_reward=jnp.full((), -jnp.inf, dtype),
            num_updates=jnp.zeros((), jnp.int32),
            hyperparams=hp,
        )

    def ask(self, key: Array, state: PGPEState):
        """Sample the population.

        Returns:
          ``(population, ask_state)``; for symmetric sampling the population is
          ``[μ_k + ε; μ_k − ε]`` of shape ``(2·num_pairs, n)``: rows p and num_pairs + p
          are a pair.
        """
        mixture = state.mixture
        if mixture.means.shape != (self.num_components, self.num_params):
            raise ValueError(
                f"state's mixture has shape {mixture.means.shape}, this strategy expects "
                f"({self.num_components}, {self.num_params}) (num_components, num_params)"
            )
        if self.sampling == "symmetric":
            centres, eps, comps, chosen = dist.sample_symmetric(
                key, mixture, self.num_samples, return_chosen=True
            )
            population = jnp.concatenate([centres + eps, centres - eps], axis=0)
            return population, SymmetricAsk(eps, comps, chosen)
        samples, comps = dist.sample(key, mixture, self.num_samples)
        return samples, BaselineAsk(samples, comps)

    def _tell(self, state: PGPEState, ask_state, rewards: Array) -> PGPEState:
        hp = state.hyperparams
        best, m, baseline = self._reward_statistics(state, rewards)
        if self.sampling == "symmetric":
            per_pair = self._pair_gradients(ask_state, rewards, baseline, m, hp)
            mask = dist.component_mask(ask_state.components, self.num_components)
            grads = self._scatter(mask, *per_pair)
        else:
            grads = self._baseline_gradient(state.mixture, ask_state, rewards, baseline, m, hp)
        mixture, opt_state = self._apply(state, grads)
        return self._next_state(state, mixture, opt_state, rewards, baseline, best)

    def _guarded_tell(self, state: PGPEState, ask_state, rewards: Array, any_finite) -> PGPEState:
        if not self._sparse:
            return super()._guarded_tell(state, ask_state, rewards, any_finite)
        return self._sparse_tell(state, ask_state, rewards, any_finite)

    @staticmethod
    def _reward_statistics(state: PGPEState, rewards: Array):
        """``(best reward seen, m of Sec. II-G, baseline b for this update)``."""
        best = jnp.maximum(state.best_reward, rewards.max())
        m = norm.reference_maximum(state.hyperparams.max_reward, best)
        # The first update has no history: start the baseline at this batch's mean, so
        # its σ/π factors are zero while its μ step (which needs no baseline) is taken.
        baseline = jnp.where(state.num_updates == 0, rewards.mean(), state.baseline)
        return best, m, baseline

    @staticmethod
    def _next_state(state: PGPEState, mixture, opt_state, rewards, baseline, best) -> PGPEState:
        hp = state.hyperparams
        return PGPEState(
            mixture=mixture,
            opt_state=opt_state,
            baseline=norm.moving_average(baseline, rewards.mean(), hp.baseline_decay),
            best_reward=best,
            num_updates=state.num_updates + 1,
            hyperparams=hp,
        )

    def center(self, state: PGPEState) -> Array:
        """The mean of each parameter's heaviest component, ``(num_params,)``."""
        return dist.mode_point(state.mixture)

    # -- gradient estimates -------------------------------------------------------------
    def _pair_gradients(self, ask: SymmetricAsk, rewards, baseline, m, hp):
        """Per-pair ĝ of the chosen components, simplified responsibilities (Eq. 13-16).

        Returns ``(g_mu, g_std, g_pi)``, each ``(P, n)``: pair p's contribution to the
        component it chose for each parameter.
        """
        r_plus, r_minus = jnp.split(rewards, 2)
        f_mu, f_spread = norm.symmetric_factors(
            r_plus, r_minus, baseline, m, self.normalize, hp.min_factor
        )
        eps, std = ask.perturbations, ask.chosen.stds
        g_mu = f_mu[:, None] * eps  # Eq. 14 / 16 (the σ² of Eq. 13 cancels with α_i = α σ²)
        g_std = self._spread_factor(f_spread)[:, None] * (eps**2 - std**2) / std  # Eq. 15 / 16
        g_pi = jnp.broadcast_to(f_spread[:, None], eps.shape)  # Eq. 15 / 16, l_ik = 1
        return g_mu, g_std, g_pi

    def _baseline_gradient(self, mixture, ask: BaselineAsk, rewards, baseline, m, hp):
        """ĝ from single samples against the baseline (Eq. 12, 17)."""
        factor = norm.baseline_factor(rewards, baseline, m, self.normalize, hp.min_factor)
        theta = ask.samples
        if self.responsibilities == "exact":
            resp = dist.responsibilities(mixture, theta)  # (S, K, n), Eq. 11
        else:
            resp = dist.component_mask(ask.components, self.num_components).astype(theta.dtype)
        diff = theta[:, None, :] - mixture.means
        var = mixture.stds**2
        g_mu = diff  # Eq. 12: l (r − b)(θ − μ)
        g_std = (diff**2 - var) / mixture.stds  # Eq. 12: l (r − b)((θ − μ)² − σ²)/σ
        per_sample = factor[:, None, None] * resp
        spread = self._spread_factor(factor)[:, None, None] * resp
        return {
            "means": (per_sample * g_mu).mean(0),
            "stds": (spread * g_std).mean(0),
            "weights": per_sample.mean(0),  # Eq. 12: l (r − b), the paper's ∇_π form
        }

    def _spread_factor(self, factor):
        return jnp.where(factor > 0, factor, 0.0) if self.sigma_positive_only else factor

    def _scatter(self, mask, g_mu, g_std, g_pi):
        """Average per-pair contributions into their chosen components: ``(P, n) -> (K, n)``."""
        if mask.shape[0] == 1:  # one pair: no reduction over pairs (a cheaper fusion)
            into = lambda g: jnp.where(mask[0], g[0], 0.0)
        else:
            scale = 1.0 / mask.shape[0]
            into = lambda g: jnp.sum(jnp.where(mask, g[:, None, :], 0.0), axis=0) * scale
        return {"means": into(g_mu), "stds": into(g_std), "weights": into(g_pi)}

    # -- applying a step ------------------------------------------------------------------
    @staticmethod
    def _trainable(mixture: Mixture) -> dict:
        return {"means": mixture.means, "stds": mixture.stds, "weights": mixture.weights}

    def _apply(self, state: PGPEState, grads: dict):
        params = self._trainable(state.mixture)
        loss_grads = jax.tree.map(jnp.negative, grads)
        updates, opt_state = self.optimizer.update(loss_grads, state.opt_state, params)
        stepped = self._step(params, updates, state.hyperparams)
        return self._project(stepped), opt_state

    @staticmethod
    def _step(params: dict, updates: dict, hp: PGPEHyperparams) -> dict:
        """params + α · updates per group; a step that overflowed is dropped, element by element."""
        lr = {"means": hp.lr_mu, "stds": hp.lr_sigma, "weights": hp.lr_pi}
        stepped = {k: params[k] + lr[k] * updates[k] for k in params}
        return {k: jnp.where(jnp.isfinite(v), v, params[k]) for k, v in stepped.items()}

    def _floor(self, p: dict) -> dict:
        """σ >= min_std and π >= min_weight (π not yet renormalised)."""
        return {
            "weights": jnp.maximum(p["weights"], self.min_weight),
            "means": p["means"],
            "stds": jnp.maximum(p["stds"], self.min_std),
        }

    def _project(self, p: dict) -> Mixture:
        """Keep π on the simplex (floor, then renormalise) and σ positive."""
        p = self._floor(p)
        return Mixture(
            weights=p["weights"] / p["weights"].sum(-2, keepdims=True), means=p["means"], stds=p["stds"]
        )

    def _sparse_tell(self, state: PGPEState, ask: SymmetricAsk, rewards, any_finite) -> PGPEState:
        """The plain step of a symmetric update that moves one component per parameter.

        With one pair (or K = 1) each parameter has exactly one component to update, so the
        step, the floors and the finiteness guards run on those ``(1, n)`` entries, which
        are then written into the ``(K, n)`` state; π is floored and renormalised over
        every column as in :meth:`_project`. The result equals :meth:`_tell` followed by the
        whole-state guard (``tests/test_strategies.py`` checks it against the optax path).
        """
        hp, mixture = state.hyperparams, state.mixture
        best, m, baseline = self._reward_statistics(state, rewards)
        g_mu, g_std, g_pi = self._pair_gradients(ask, rewards, baseline, m, hp)
        grads = {"means": g_mu, "stds": g_std, "weights": g_pi}
        if self.num_components == 1:  # every pair moves the one component: average them
            old = self._trainable(mixture)
            grads = {k: v.mean(0, keepdims=True) for k, v in grads.items()}
        else:  # one pair
            old = self._trainable(ask.chosen)
        new = self._floor(self._step(old, grads, hp))
        new = keep_unless(any_finite, new, old)
        if self.num_components == 1:
            mixture = Mixture(weights=mixture.weights, means=new["means"], stds=new["stds"])
        else:
            # a masked select, not a scatter: XLA:CPU runs a vmapped scatter element by element
            mask = dist.component_mask(ask.components, self.num_components)[0]
            put = lambda leaf, k: jnp.where(mask, new[k], leaf)
            # π: floor and renormalise every column (one pass, as _project does)
            weights = put(mixture.weights, "weights")
            weights = jnp.where(any_finite, jnp.maximum(weights, self.min_weight), weights)
            sums = jnp.where(any_finite, weights.sum(-2, keepdims=True), 1.0)
            mixture = Mixture(
                weights=weights / sums,
                means=put(mixture.means, "means"),
                stds=put(mixture.stds, "stds"),
            )
        fresh = self._next_state(state, mixture, state.opt_state, rewards, baseline, best)
        scalars = ("baseline", "best_reward", "num_updates")
        return fresh._replace(**{f: jnp.where(any_finite, getattr(fresh, f), getattr(state, f)) for f in scalars})
