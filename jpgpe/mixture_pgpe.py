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

An update turns the rewards into a gradient estimate ĝ for (π, μ, σ) (Eq. 12-17, this
module) and applies it with :mod:`jpgpe.kernels`: through an optax transformation scaled by
α_π, α_μ, α_σ, then π projected back onto the simplex and σ kept positive and finite.
"""
from __future__ import annotations

import copy
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import distributions as dist
from . import kernels
from . import mixture_options as options
from . import normalization as norm
from . import validation
from .distributions import Mixture
from .mixture_options import PAIR_RULES, PI_STEPS, pi_step_size
from .optimizers import is_plain_step
from .strategy import Strategy

Array = jax.Array


class MixtureHyperparams(NamedTuple):
    """Numeric (traceable, vmappable) hyperparameters of the PGPE family.

    Attributes:
      lr_mu, lr_sigma, lr_pi: step sizes α_μ, α_σ, α_π (> 0).
      baseline_decay: b ← decay·b + (1 − decay)·mean reward, in [0, 1).
      max_reward: the known maximum reward m of Sec. II-G, or NaN to use the best seen.
      min_factor: floor of the normalised σ/π reward factor (the original author's code
        clips it at −1); −inf disables the floor.
      max_reward_decay: γ_m in [0, 1] of the running maximum used as m when ``max_reward``
        is NaN: m ← max(best reward of the batch, b + γ_m (m − b)); 1 (the default) keeps
        the best reward seen so far.
      prune_below: π_ik below this after a step is set to 0 and its mass goes to the
        survivors (each parameter's heaviest component always stays), in [0, 1); 0 prunes
        nothing. Used only by a strategy built with ``prune_below`` a number (see
        :class:`MixturePGPE`); :func:`jpgpe.kernels.prune`.
    """

    lr_mu: Any
    lr_sigma: Any
    lr_pi: Any
    baseline_decay: Any
    max_reward: Any
    min_factor: Any
    max_reward_decay: Any = 1.0
    prune_below: Any = 0.0


class MixtureState(NamedTuple):
    """State of a PGPE-family strategy (a pytree).

    Attributes:
      mixture: the search distribution, ``(K, n)`` leaves.
      opt_state: the optax transformation's state over ``{"means", "stds", "weights"}``.
      baseline: moving-average reward baseline b (scalar).
      best_reward: the running maximum behind m (scalar; −inf before the first update):
        the best reward seen so far unless ``max_reward_decay`` < 1.
      num_updates: updates done (int scalar).
      hyperparams: the :class:`MixtureHyperparams` in force.
    """

    mixture: Mixture
    opt_state: Any
    baseline: Array
    best_reward: Array
    num_updates: Array
    hyperparams: MixtureHyperparams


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
      num_pairs: symmetric pairs per update (``sampling="symmetric"``; population 2·pairs).
      pair_rule: how the pairs of one update combine (symmetric sampling; all equal at one
        pair): ``"mean"`` (ĝ = the mean of the pairs' contributions, the default), ``"sum"``
        (their sum: every pair keeps the pull it has alone), ``"sqrt"`` (the sum / √pairs)
        or ``"sequential"`` (one one-pair update per pair, in order, from the evolving
        state). See :data:`jpgpe.mixture_options.PAIR_RULES`.
      num_samples: samples per update (``sampling="baseline"``). 1 is the paper's protocol.
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      pi_step: ``"fixed"`` (α_π = ``lr_pi``) or ``"kl_matched"`` (α_π = 2 α_σ / √(K − 1),
        the step whose KL divergence per update equals the σ step's; ``lr_pi`` is then
        unused); see :func:`jpgpe.mixture_options.pi_step_size`.
      normalize: reward normalisation of Sec. II-G (Eq. 16, 17).
      max_reward: known maximum reward m (None: best reward seen so far).
      max_reward_decay: with ``max_reward=None``, m is a running maximum that decays
        towards the baseline by this factor per update (1: the best reward seen so far).
      baseline_decay: moving-average decay of the baseline.
      baseline_update: ``"after"`` (the factors use the baseline of earlier batches, then
        it takes in this batch, as the author's code does) or ``"before"`` (it takes in this
        batch first, and the factors use the updated baseline).
      min_factor: floor of the normalised σ/π factor; −inf: no floor. None (the default):
        no floor with symmetric sampling, −1 with baseline sampling and normalisation (its
        one factor per sample also drives the μ step). −1 everywhere is the original
        author's mixture code and the paper's figures (:data:`jpgpe.presets.PAPER_MIN_FACTOR`).
      sigma_positive_only: update σ only from samples whose factor is > 0, as the original
        author's code does (this keeps σ > 0 whenever α_σ < 1 with normalisation).
      optimizer: optax transformation for −ĝ (default: the paper's plain step,
        :func:`jpgpe.optimizers.paper_step`); see :mod:`jpgpe.optimizers`.
      init_std: initial σ of every component: None (the near-uniform default), a number,
        or ``"interval"``: (high − low)/√12, the σ of the uniform distribution on the
        interval (PGPE's initial σ), so that every component spans the whole interval.
      prune_below: None (the default: no pruning step is compiled in, and per-run
        values above 0 are refused) or a threshold in [0, 1): π below it is pruned into
        the survivors after every step, the threshold traced per run (see
        :class:`MixtureHyperparams`; 0 prunes nothing).
      bounded_means: keep every component mean inside ``init_interval`` (clipped after
        each step), for tasks whose search space is that box.
      min_std, min_weight: floors that keep σ > 0 and π > 0 in floating point.
      dtype: float dtype of the state.
    """

    Hyperparams = MixtureHyperparams

    def __init__(
        self,
        num_params: int,
        init_interval=(-1.0, 1.0),
        *,
        num_components: int = 10,
        sampling: str = "symmetric",
        responsibilities: str | None = None,
        num_pairs: int | None = None,
        num_samples: int | None = None,
        pair_rule: str = "mean",
        lr_mu: float = 0.2,
        lr_sigma: float = 0.2,
        lr_pi: float = 0.1,
        pi_step: str = "fixed",
        normalize: bool = True,
        max_reward: float | None = None,
        baseline_decay: float = 0.9,
        baseline_update: str = "after",
        max_reward_decay: float = 1.0,
        min_factor: float | None = None,
        sigma_positive_only: bool = True,
        optimizer: optax.GradientTransformation | None = None,
        init_std: float | str | None = None,
        prune_below: float | None = None,
        bounded_means: bool = False,
        min_std: float = 1e-8,
        min_weight: float = 1e-6,
        dtype=None,
    ):
        super().__init__(num_params, init_interval, dtype)
        self.num_components = validation.positive_int("num_components", num_components)
        self.sampling = validation.one_of("sampling", sampling, {"symmetric", "baseline"})
        self.responsibilities = options.responsibilities(sampling, responsibilities)
        self.num_pairs, self.num_samples = options.draw_counts(sampling, num_pairs, num_samples)
        self.population_size = 2 * self.num_pairs if sampling == "symmetric" else self.num_samples
        self.pair_rule = options.pair_rule(sampling, pair_rule)
        self.normalize = bool(normalize)
        self.pi_step = validation.one_of("pi_step", pi_step, set(PI_STEPS))
        self.baseline_update = validation.one_of("baseline_update", baseline_update,
                                                 {"after", "before"})
        self.sigma_positive_only = bool(sigma_positive_only)
        self.optimizer = options.optimizer(optimizer)
        self.fused = kernels.use_fused(is_plain_step(self.optimizer), sampling == "symmetric",
                                       self.num_components, self.num_pairs)
        self.init_std = options.init_std(init_std, self.init_interval)
        self.bounded_means = bool(bounded_means)
        self.prunes = prune_below is not None
        self.min_std = float(validation.positive("min_std", min_std))
        self.min_weight = float(validation.in_unit_interval("min_weight", min_weight))
        if min_factor is None:  # docs/lab-notes/DEFAULTS.md
            min_factor = -1.0 if normalize and sampling == "baseline" else -float("inf")
        hp = MixtureHyperparams(
            lr_mu=lr_mu, lr_sigma=lr_sigma, lr_pi=lr_pi, baseline_decay=baseline_decay,
            max_reward=float("nan") if max_reward is None else max_reward, min_factor=min_factor,
            max_reward_decay=max_reward_decay,
            prune_below=0.0 if prune_below is None else prune_below,
        )
        self.check_hyperparams(hp)
        self._default_hyperparams = hp
        self._one_pair = self._one_pair_twin() if self.pair_rule == "sequential" else None

    def _one_pair_twin(self) -> "MixturePGPE":
        """This strategy with one pair per update: the sub-step of ``pair_rule="sequential"``."""
        twin = copy.copy(self)
        twin.num_pairs, twin.population_size, twin.pair_rule = 1, 2, "mean"
        twin._one_pair = None
        twin.fused = kernels.use_fused(is_plain_step(self.optimizer), True,
                                       self.num_components, 1)
        return twin

    def _check_hyperparam_values(self, hp: MixtureHyperparams) -> None:
        validation.positive("lr_mu", hp.lr_mu)
        validation.positive("lr_sigma", hp.lr_sigma)
        validation.positive("lr_pi", hp.lr_pi)
        validation.in_unit_interval("baseline_decay", hp.baseline_decay)
        if np.any(np.isinf(validation.as_numbers("max_reward", hp.max_reward))):
            raise ValueError(f"max_reward must be finite (or None/NaN for 'best seen'), got {hp.max_reward!r}")
        validation.as_numbers("min_factor", hp.min_factor)
        validation.in_unit_interval("max_reward_decay", hp.max_reward_decay, closed_right=True)
        validation.in_unit_interval("prune_below", hp.prune_below)
        if not self.prunes and np.any(np.asarray(hp.prune_below) > 0):
            raise ValueError(
                f"prune_below > 0 (got {hp.prune_below!r}) needs a strategy that prunes: "
                "build it with prune_below=<threshold in [0, 1)> (0 allowed; the threshold "
                "is then traced per run); this one was built with prune_below=None")

    def _describe(self):
        draws = {"num_pairs": self.num_pairs} if self.sampling == "symmetric" else {
            "num_samples": self.num_samples}
        return {
            **super()._describe(),
            "num_components": self.num_components,
            "sampling": self.sampling,
            "responsibilities": self.responsibilities,
            **draws,
            **({} if self.pair_rule == "mean" else {"pair_rule": self.pair_rule}),
            "normalize": self.normalize,
            **({} if self.baseline_update == "after" else {"baseline_update": "before"}),
            **({} if self.pi_step == "fixed" else {"pi_step": self.pi_step}),
            **({"bounded_means": True} if self.bounded_means else {}),
            **({"prunes": True} if self.prunes else {}),
            **self._describe_numerics(),
        }

    def _describe_numerics(self) -> dict:
        """The static options away from their defaults that ``_describe`` names (so that a
        checkpoint's fingerprint tells them apart); a custom optimizer is named "custom"."""
        return {
            **({} if self.sigma_positive_only else {"sigma_positive_only": False}),
            **({} if self.init_std is None else {"init_std": self.init_std}),
            **({} if is_plain_step(self.optimizer) else {"optimizer": "custom"}),
            **({} if self.min_std == 1e-8 else {"min_std": self.min_std}),
            **({} if self.min_weight == 1e-6 else {"min_weight": self.min_weight}),
        }

    def sample_axes(self) -> dict[str, int]:
        axes = {"population": self.population_size}
        if self.sampling == "symmetric":
            axes["pairs"] = self.num_pairs
        return axes

    def ask_state_axes(self, ask_state):
        axis = "pairs" if self.sampling == "symmetric" else "population"
        return jax.tree.map(lambda _: axis, ask_state)

    # -- the three verbs ----------------------------------------------------------------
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
            key, self.num_params, self.num_components, low, high, self.init_std, hp.lr_mu.dtype
        )
        if mean is not None:
            mean = self._check_vector("mean", mean).astype(mixture.means.dtype)
            shift = mean - (0.5 * (low + high) if self.num_components > 1 else mixture.means[0])
            mixture = mixture._replace(means=mixture.means + shift)
        dtype = mixture.means.dtype
        return MixtureState(
            mixture=mixture,
            opt_state=self.optimizer.init(kernels.as_groups(mixture)),
            baseline=jnp.zeros((), dtype),
            best_reward=jnp.full((), -jnp.inf, dtype),
            num_updates=jnp.zeros((), jnp.int32),
            hyperparams=hp,
        )

    def ask(self, key: Array, state: MixtureState):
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
            centers, eps, comps, chosen = dist.sample_symmetric(
                key, mixture, self.num_pairs, return_chosen=True
            )
            population = jnp.concatenate([centers + eps, centers - eps], axis=0)
            return population, SymmetricAsk(eps, comps, chosen)
        samples, comps = dist.sample(key, mixture, self.num_samples)
        return samples, BaselineAsk(samples, comps)

    def _guarded_tell(self, state: MixtureState, ask_state, rewards: Array, ok) -> MixtureState:
        """One update (Eq. 12-17); where ``ok`` is false (no finite reward) the state stays."""
        if self._one_pair is not None and self.num_pairs > 1:
            return self._sequential_tell(state, ask_state, rewards, ok)
        hp = state.hyperparams
        best, m, baseline = self._reward_statistics(state, rewards, self.baseline_update)
        lr = {"means": hp.lr_mu, "stds": hp.lr_sigma,
              "weights": pi_step_size(self.pi_step, hp, self.num_components)}
        floors = (self.min_std, self.min_weight)
        limits = dict(prune_below=hp.prune_below if self.prunes else None,
                      mean_bounds=self.init_interval if self.bounded_means else None)
        if self.sampling == "symmetric":
            per_pair = self._pair_gradients(ask_state, rewards, baseline, m, hp)
        if self.fused:
            mixture = self._fused_update(state.mixture, ask_state, per_pair, lr, floors, ok,
                                         limits)
            opt_state = state.opt_state
        else:
            if self.sampling == "symmetric":
                mask = dist.component_mask(ask_state.components, self.num_components)
                grads = self._average_into_components(mask, per_pair)
            else:
                grads = self._baseline_gradient(state.mixture, ask_state, rewards, baseline, m, hp)
            mixture, opt_state = kernels.dense_update(
                self.optimizer, state.opt_state, state.mixture, grads, lr, *floors, ok,
                **limits)
        fresh = self._next_state(state, mixture, opt_state, rewards, baseline, best,
                                 self.baseline_update)
        scalars = ("baseline", "best_reward", "num_updates")
        return fresh._replace(**kernels.tree_select(
            ok, {f: getattr(fresh, f) for f in scalars}, {f: getattr(state, f) for f in scalars}))

    def _sequential_tell(self, state: MixtureState, ask: SymmetricAsk, rewards, ok):
        """``pair_rule="sequential"``: the one-pair update (Eq. 14-16) once per pair, in order.

        Each sub-step sees the state the previous one left (mixture, baseline b, maximum m);
        the pairs were all drawn from the state at the start. A sub-step moves the
        components its pair chose from their current values (its ε is the pair's own, as
        θ± = μ ± ε fixes it). ``num_updates`` counts updates, not sub-steps.
        """
        r_plus, r_minus = jnp.split(rewards, 2)

        def sub_step(s, pair):
            eps, comps, rp, rm = pair
            chosen = Mixture(*(dist.take_components(leaf, comps[None]) for leaf in s.mixture))
            one = SymmetricAsk(eps[None], comps[None], chosen)
            return self._one_pair._guarded_tell(s, one, jnp.stack([rp, rm]), ok), None

        pairs = (ask.perturbations, ask.components, r_plus, r_minus)
        state_out, _ = jax.lax.scan(sub_step, state, pairs)
        return state_out._replace(num_updates=jnp.where(ok, state.num_updates + 1,
                                                        state.num_updates))

    def _fused_update(self, mixture, ask: SymmetricAsk, per_pair: dict, lr, floors, ok,
                      limits: dict):
        """:func:`jpgpe.kernels.fused_update` on the one entry per parameter that moves."""
        if self.num_components == 1:  # every pair moves the one component
            entries, mask = kernels.as_groups(mixture), None
            grads = self._average_into_components(None, per_pair)
        else:  # one pair
            entries, grads = kernels.as_groups(ask.chosen), per_pair
            mask = dist.component_mask(ask.components, self.num_components)[0]
        return kernels.fused_update(mixture, entries, grads, mask, lr, *floors, ok, **limits)

    @staticmethod
    def _reward_statistics(state: MixtureState, rewards: Array, baseline_update: str = "after"):
        """``(running maximum, m of Sec. II-G, baseline b for this update)``."""
        hp = state.hyperparams
        # The first update has no history: start the baseline at this batch's mean, so
        # its σ/π factors are zero while its μ step (which needs no baseline) is taken.
        baseline = jnp.where(state.num_updates == 0, rewards.mean(), state.baseline)
        if baseline_update == "before":  # this batch enters b before the factors use it
            baseline = norm.moving_average(baseline, rewards.mean(), hp.baseline_decay)
        best = norm.running_maximum(state.best_reward, rewards.max(), baseline,
                                    hp.max_reward_decay)
        m = norm.reference_maximum(hp.max_reward, best)
        return best, m, baseline

    @staticmethod
    def _next_state(state: MixtureState, mixture, opt_state, rewards, baseline, best,
                    baseline_update: str = "after") -> MixtureState:
        hp = state.hyperparams
        if baseline_update == "after":
            baseline = norm.moving_average(baseline, rewards.mean(), hp.baseline_decay)
        return MixtureState(
            mixture=mixture,
            opt_state=opt_state,
            baseline=baseline,
            best_reward=best,
            num_updates=state.num_updates + 1,
            hyperparams=hp,
        )

    def center(self, state: MixtureState) -> Array:
        """The mean of each parameter's heaviest component, ``(num_params,)``; for a batch
        of states (leading axes, e.g. ``OptimizeResult.final_state``) one per state."""
        if state.mixture.means.ndim > 2:
            return jax.vmap(self.center)(state)
        return dist.center(state.mixture)

    # -- gradient estimates -------------------------------------------------------------
    def _pair_gradients(self, ask: SymmetricAsk, rewards, baseline, m, hp) -> dict:
        """Per-pair ĝ of the chosen components, simplified responsibilities (Eq. 13-16).

        Returns ``{"means", "stds", "weights"}``, each ``(P, n)``: pair p's contribution to
        the component it chose for each parameter.
        """
        r_plus, r_minus = jnp.split(rewards, 2)
        f_mu, f_spread = norm.symmetric_factors(
            r_plus, r_minus, baseline, m, self.normalize, hp.min_factor
        )
        eps, std = ask.perturbations, ask.chosen.stds
        return {
            "means": f_mu[:, None] * eps,  # Eq. 14 / 16 (the σ² of Eq. 13 cancels with α σ²)
            "stds": self._spread_factor(f_spread)[:, None] * (eps**2 - std**2) / std,  # Eq. 15/16
            "weights": jnp.broadcast_to(f_spread[:, None], eps.shape),  # Eq. 15/16, l_ik = 1
        }

    def _average_into_components(self, mask, per_pair: dict) -> dict:
        """The pairs' contributions per component, combined by ``pair_rule``: ``(P, n) ->
        (K, n)``: Σ_p c · ĝ_p over the pairs that chose each component, c =
        :data:`PAIR_RULES` ``[pair_rule](P)`` (1/P for the paper's mean).

        ``mask`` ``(P, K, n)`` marks each pair's chosen components (unused for K = 1).
        """
        if self.num_components == 1 and self.pair_rule == "mean":  # every pair chose it
            return {k: v.mean(0, keepdims=True) for k, v in per_pair.items()}
        scale = PAIR_RULES[self.pair_rule](self.num_pairs)
        if self.num_components == 1:
            return {k: v.sum(0, keepdims=True) * scale for k, v in per_pair.items()}
        if self.num_pairs == 1:  # no reduction over pairs (a cheaper fusion)
            return {k: jnp.where(mask[0], v[0], 0.0) for k, v in per_pair.items()}
        return {k: jnp.sum(jnp.where(mask, v[:, None, :], 0.0), axis=0) * scale
                for k, v in per_pair.items()}

    def _baseline_gradient(self, mixture, ask: BaselineAsk, rewards, baseline, m, hp) -> dict:
        """ĝ from single samples against the baseline (Eq. 12, 17)."""
        factor = norm.baseline_factor(rewards, baseline, m, self.normalize, hp.min_factor)
        theta = ask.samples
        if self.responsibilities == "exact":
            resp = dist.responsibilities(mixture, theta)  # (S, K, n), Eq. 11
        else:
            resp = dist.component_mask(ask.components, self.num_components).astype(theta.dtype)
        diff = theta[:, None, :] - mixture.means
        g_std = (diff**2 - mixture.stds**2) / mixture.stds  # Eq. 12: ((θ − μ)² − σ²)/σ
        per_sample = factor[:, None, None] * resp
        spread = self._spread_factor(factor)[:, None, None] * resp
        return {
            "means": (per_sample * diff).mean(0),  # Eq. 12: l (r − b)(θ − μ)
            "stds": (spread * g_std).mean(0),
            "weights": per_sample.mean(0),  # Eq. 12: l (r − b), the paper's ∇_π form
        }

    def _spread_factor(self, factor):
        return jnp.where(factor > 0, factor, 0.0) if self.sigma_positive_only else factor
