"""The symmetric-pairs estimator: SyS-MPGPE (Sec. II-D, II-F, Eq. 13-16), and PGPE at K = 1.

For every pair and parameter a component k is drawn with probability π_ik; the pair is
μ_ik ± ε with ε ~ N(0, σ_ik²), and only the chosen components move, with the symmetric
PGPE rules and the reward normalisation of Sec. II-G (simplified responsibilities: the
chosen component has l_ik = 1, the others 0):

    Δμ_ik = α_μ ε (r⁺ − r⁻)/(2m − r⁺ − r⁻)                  (Eq. 14, 16)
    Δσ_ik = α_σ f (ε² − σ_ik²)/σ_ik,   Δπ_ik = α_π f          (Eq. 15, 16)

with f = ((r⁺ + r⁻)/2 − b)/(m − b); π is then renormalised. Several pairs per update
average their contributions per component.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import distributions as dist
from .. import updates, validation
from .. import normalization as norm
from ..distributions import Mixture
from ..strategy import register
from .mixture import MixturePGPE, MixtureState

Array = jax.Array


class SymmetricAsk(NamedTuple):
    """What ``tell`` needs from ``ask``: ``(P, n)`` perturbations, the chosen components,
    and those components' π, μ, σ (a :class:`Mixture` of ``(P, n)`` leaves)."""

    perturbations: Array
    components: Array
    chosen: Mixture


@register(label="SyS-MPGPE", slug="sys_mpgpe",
          examples={"": dict(num_components=4, num_pairs=3),
                    "1pair": dict(num_components=4, num_pairs=1)})
@dataclasses.dataclass(frozen=True, repr=False)
class SysMPGPE(MixturePGPE):
    """SyS-MPGPE: a mixture of K Gaussians per parameter, one component chosen per sample,
    symmetric pairs (module docstring). Rewards are maximised. The default step sizes are
    the paper's "standard" values (Figs. 3/4).

    Example::

        s = jpgpe.SysMPGPE(200, (-5.12, 5.12), lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625)
        res = jpgpe.optimize(s, jpgpe.tasks.rastrigin.rastrigin, jax.random.key(0),
                             num_evaluations=200_000, num_runs=100)

    Args:
      num_pairs: symmetric pairs per update (1 = the paper); population ``(2·num_pairs, n)``:
        rows p and num_pairs + p are a pair.
      The other options are those of :class:`~jpgpe.strategies.mixture.MixturePGPE`.
    """

    num_pairs: int = 1

    def _check_draws(self) -> None:
        self._set("num_pairs", validation.positive_int("num_pairs", self.num_pairs))

    @property
    def population_size(self) -> int:
        return 2 * self.num_pairs

    @property
    def fused(self) -> bool:
        """Whether updates take :func:`jpgpe.updates.fused_update` (see :func:`updates.use_fused`)."""
        return updates.use_fused(self.num_components, self.num_pairs)

    def sample_axes(self) -> dict[str, int]:
        return {"population": self.population_size, "pairs": self.num_pairs}

    def ask_state_axes(self, ask_state):
        return jax.tree.map(lambda _: "pairs", ask_state)

    def ask(self, key: Array, state: MixtureState):
        """``(population, ask_state)``: ``[μ_k + ε; μ_k − ε]`` of shape ``(2·num_pairs, n)``."""
        self._check_mixture(state.mixture)
        centers, eps, comps, chosen = dist.sample_symmetric(
            key, state.mixture, self.num_pairs, return_chosen=True)
        # μ + s·ε for s = +1, -1 (exactly μ + ε and μ − ε): one elementwise producer that a
        # GPU fuses into the fitness's first fusion, where a concatenate was a kernel of its own
        signs = jnp.array([1.0, -1.0], eps.dtype)[:, None, None]
        population = (centers[None] + signs * eps[None]).reshape(-1, eps.shape[-1])
        return population, SymmetricAsk(eps, comps, chosen)

    def _guarded_tell(self, state: MixtureState, ask: SymmetricAsk, batch: norm.Batch):
        """One update (Eq. 14-16); where no reward of ``batch`` is finite the state stays."""
        hp, ok = state.hyperparams, batch.any_finite
        best, m, baseline = self._reward_statistics(state, batch)
        per_pair = self._pair_gradients(ask, batch.rewards, baseline, m, hp)
        lr = self._step_sizes(hp)
        if self.fused:
            mixture = self._fused_update(state.mixture, ask, per_pair, lr, ok)
        else:
            mask = dist.component_mask(ask.components, self.num_components)
            mixture = updates.dense_update(
                state.mixture, self._average_into_components(mask, per_pair), lr, ok)
        return self._next_state(state, mixture, batch, baseline, best)

    def _pair_gradients(self, ask: SymmetricAsk, rewards, baseline, m, hp) -> dict:
        """Per-pair ĝ of the chosen components (Eq. 13-16): ``{"means", "stds", "weights"}``,
        each ``(P, n)``: pair p's contribution to the component it chose for each parameter."""
        r_plus, r_minus = jnp.split(rewards, 2)
        f_mu, f_spread = norm.symmetric_factors(r_plus, r_minus, baseline, m, hp.min_factor)
        eps, std = ask.perturbations, ask.chosen.stds
        return {
            "means": f_mu[:, None] * eps,  # Eq. 14 / 16 (the σ² of Eq. 13 cancels with α σ²)
            "stds": self._spread_factor(f_spread)[:, None] * (eps**2 - std**2) / std,  # Eq. 15/16
            "weights": jnp.broadcast_to(f_spread[:, None], eps.shape),  # Eq. 15/16, l_ik = 1
        }

    def _average_into_components(self, mask, per_pair: dict) -> dict:
        """The pairs' mean contribution per component, ``(P, n) -> (K, n)``: Σ_p ĝ_p / P
        over the pairs that chose each component (``mask`` ``(P, K, n)``; unused at K = 1)."""
        if self.num_components == 1:  # every pair chose it
            return {k: v.mean(0, keepdims=True) for k, v in per_pair.items()}
        if self.num_pairs == 1:  # no reduction over pairs (a cheaper fusion)
            return {k: jnp.where(mask[0], v[0], 0.0) for k, v in per_pair.items()}
        scale = 1.0 / self.num_pairs
        return {k: jnp.sum(jnp.where(mask, v[:, None, :], 0.0), axis=0) * scale
                for k, v in per_pair.items()}

    def _fused_update(self, mixture, ask: SymmetricAsk, per_pair: dict, lr, ok):
        """:func:`jpgpe.updates.fused_update` on the one entry per parameter that moves."""
        if self.num_components == 1:  # every pair moves the one component
            entries, mask = updates.as_groups(mixture), None
            grads = self._average_into_components(None, per_pair)
        else:  # one pair
            entries, grads = updates.as_groups(ask.chosen), per_pair
            mask = dist.component_mask(ask.components, self.num_components)[0]
        return updates.fused_update(mixture, entries, grads, mask, lr, ok)
