"""The baseline-samples estimator with exact responsibilities: MPGPE (Sec. II-C, II-E).

Each update draws single samples θ from the mixture, compares each reward with the
moving-average baseline b and moves every component by its exact responsibility
l_ik = π_ik N(θ_i | μ_ik, σ_ik²) / p(θ_i) (Eq. 11), with the reward normalisation of
Eq. 17, f = (r − b)/(m − b):

    Δμ_ik = α_μ f l_ik (θ_i − μ_ik),  Δσ_ik = α_σ f l_ik ((θ_i − μ_ik)² − σ_ik²)/σ_ik,
    Δπ_ik = α_π f l_ik                                                   (Eq. 12, 17)

(the paper's ∇_π form). K = 1 is PGPE with baseline sampling (Sec. II-B, II-E).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar, NamedTuple

import jax

from .. import distributions as dist
from .. import updates, validation
from .. import normalization as norm
from ..strategy import register
from .mixture import MixturePGPE, MixtureState

Array = jax.Array


class BaselineAsk(NamedTuple):
    """What ``tell`` needs from ``ask``: the ``(S, n)`` samples."""

    samples: Array


@register(label="MPGPE", slug="mpgpe",
          examples={"": dict(num_components=4, num_samples=3),
                    "K1": dict(num_components=1, num_samples=3)})
@dataclasses.dataclass(frozen=True, repr=False)
class MPGPE(MixturePGPE):
    """Multimodal PGPE with the full mixture of K Gaussians per parameter, baseline
    sampling and exact responsibilities (module docstring). Rewards are maximised.

    Args:
      num_samples: samples per update (the paper: 1); population ``(num_samples, n)``.
      The other options are those of :class:`~jpgpe.strategies.mixture.MixturePGPE`;
      ``min_factor=None`` is the floor −1 here: without it one very bad sample moves μ by
      an unbounded multiple of its step.
    """

    DEFAULT_MIN_FACTOR: ClassVar[float] = -1.0

    num_samples: int = 1

    def _check_draws(self) -> None:
        self._set("num_samples", validation.positive_int("num_samples", self.num_samples))

    @property
    def population_size(self) -> int:
        return self.num_samples

    def ask(self, key: Array, state: MixtureState):
        """``(samples, ask_state)``: ``(num_samples, n)`` draws from the mixture."""
        self._check_mixture(state.mixture)
        samples, _ = dist.sample(key, state.mixture, self.num_samples)
        return samples, BaselineAsk(samples)

    def _guarded_tell(self, state: MixtureState, ask: BaselineAsk, batch: norm.Batch):
        """One update (Eq. 11, 12, 17); where no reward of ``batch`` is finite the state stays."""
        hp = state.hyperparams
        best, m, baseline = self._reward_statistics(state, batch)
        grads = self._gradient(state.mixture, ask.samples, batch.rewards, baseline, m, hp)
        mixture = updates.dense_update(state.mixture, grads, self._step_sizes(hp),
                                       batch.any_finite)
        return self._next_state(state, mixture, batch, baseline, best)

    def _gradient(self, mixture, theta, rewards, baseline, m, hp) -> dict:
        """ĝ from single samples against the baseline (Eq. 11, 12, 17), ``(K, n)`` per group."""
        factor = norm.baseline_factor(rewards, baseline, m, hp.min_factor)
        resp = dist.responsibilities(mixture, theta)  # (S, K, n), Eq. 11
        diff = theta[:, None, :] - mixture.means
        g_std = (diff**2 - mixture.stds**2) / mixture.stds  # Eq. 12: ((θ − μ)² − σ²)/σ
        per_sample = factor[:, None, None] * resp
        spread = self._spread_factor(factor)[:, None, None] * resp
        return {
            "means": (per_sample * diff).mean(0),  # Eq. 12: l (r − b)(θ − μ)
            "stds": (spread * g_std).mean(0),
            "weights": per_sample.mean(0),  # Eq. 12: l (r − b), the paper's ∇_π form
        }
