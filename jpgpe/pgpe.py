"""PGPE with one Gaussian per parameter (Sec. II-B), symmetric (II-F) or baseline (II-E)."""
from __future__ import annotations

from .mixture_pgpe import MixturePGPE


class PGPE(MixturePGPE):
    """Policy Gradients with Parameter-based Exploration (Sehnke et al., 2010).

    One Gaussian N(μ_i, σ_i²) per parameter: the K = 1 case of the shared engine
    :class:`jpgpe.mixture_pgpe.MixturePGPE`. Rewards are maximised.

    Args:
      num_params: n, the length of the parameter vector.
      init_interval: ``(low, high)``: μ starts uniform in it, σ at its width/√12.
      num_pairs: symmetric pairs per update (``sampling="symmetric"``, default 1);
        population 2·num_pairs.
      num_samples: samples per update (``sampling="baseline"``, default 1).
      lr_mu, lr_sigma: α_μ, α_σ.
      sampling: ``"symmetric"`` (Eq. 14-16, default) or ``"baseline"`` (Eq. 12, 17).
      **kwargs: any other option of :class:`~jpgpe.mixture_pgpe.MixturePGPE`
        (normalize, max_reward, baseline_decay, optimizer, init_std, ...).

    Population from ``ask``: ``(2·num_pairs, n)`` (symmetric; rows p and P + p are μ ± ε)
    or ``(num_samples, n)`` (baseline).
    """

    def __init__(self, num_params, init_interval=(-1.0, 1.0), *, num_pairs=None, num_samples=None,
                 lr_mu=0.2, lr_sigma=0.2, sampling="symmetric", **kwargs):
        for name in ("lr_pi", "num_components"):
            if name in kwargs:
                raise TypeError(f"PGPE has one Gaussian per parameter: {name} does not apply "
                                "(use jpgpe.SysMPGPE or jpgpe.MPGPE for a mixture)")
        super().__init__(
            num_params, init_interval, num_components=1, sampling=sampling,
            num_pairs=num_pairs, num_samples=num_samples, lr_mu=lr_mu, lr_sigma=lr_sigma,
            lr_pi=1.0, **kwargs,
        )
