"""Simplified MultiPGPE with symmetric sampling, SyS-MPGPE (Sec. II-D, II-F, Eq. 13-16)."""
from __future__ import annotations

from .mixture_pgpe import MixturePGPE


class SysMPGPE(MixturePGPE):
    """SyS-MPGPE: a mixture of K Gaussians per parameter, one component chosen per sample.

    For every pair and parameter a component k is drawn with probability π_ik; the pair is
    μ_ik ± ε with ε ~ N(0, σ_ik²), and only the chosen components are updated, with the
    symmetric PGPE rules and reward normalisation (Eq. 14-16); Δπ_ik = α_π f for the chosen
    component. Rewards are maximised.

    Args:
      num_params: n.
      init_interval: ``(low, high)``: K means at the centres of K equal cells, σ = cell/√2.
      num_components: K (the paper uses 10).
      num_pairs: symmetric pairs per update (1 = the paper); population ``(2·num_pairs, n)``.
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      **kwargs: other options of :class:`~jpgpe.mixture_pgpe.MixturePGPE`.
    """

    def __init__(self, num_params, init_interval=(-1.0, 1.0), *, num_components=10,
                 num_pairs=1, lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1, **kwargs):
        super().__init__(
            num_params, init_interval, num_components=num_components, sampling="symmetric",
            num_samples=num_pairs, lr_mu=lr_mu, lr_sigma=lr_sigma, lr_pi=lr_pi, **kwargs,
        )

    @property
    def num_pairs(self) -> int:
        return self.num_samples
