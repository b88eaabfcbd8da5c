"""MultiPGPE: full mixture, baseline sampling, exact responsibilities (Sec. II-C, II-E)."""
from __future__ import annotations

from .mixture_pgpe import MixturePGPE


class MPGPE(MixturePGPE):
    """Multimodal PGPE with the full mixture of K Gaussians per parameter.

    Each update draws ``num_samples`` parameter vectors from the mixture, compares each
    reward with the moving-average baseline and moves every component by its exact
    responsibility l_ik (Eq. 11), with the reward normalisation of Eq. 17. Rewards are
    maximised.

    Args:
      num_params: n.
      init_interval: ``(low, high)``: K means at the centers of K equal cells, σ = cell/√2.
      num_components: K (the paper uses 10).
      num_samples: samples per update (the paper: 1); population ``(num_samples, n)``.
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      **kwargs: other options of :class:`~jpgpe.mixture_pgpe.MixturePGPE`.
    """

    def __init__(self, num_params, init_interval=(-1.0, 1.0), *, num_components=10,
                 num_samples=1, lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1, **kwargs):
        kwargs.setdefault("responsibilities", "exact")
        super().__init__(
            num_params, init_interval, num_components=num_components, sampling="baseline",
            num_samples=num_samples, lr_mu=lr_mu, lr_sigma=lr_sigma, lr_pi=lr_pi, **kwargs,
        )
