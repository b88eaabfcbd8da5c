"""Simplified MultiPGPE with symmetric sampling, SyS-MPGPE (Sec. II-D, II-F, Eq. 13-16)."""
from __future__ import annotations

from .mixture_pgpe import MixturePGPE


class SysMPGPE(MixturePGPE):
    """SyS-MPGPE: a mixture of K Gaussians per parameter, one component chosen per sample.

    For every pair and parameter a component k is drawn with probability π_ik; the pair is
    μ_ik ± ε with ε ~ N(0, σ_ik²), and only the chosen components are updated, with the
    symmetric PGPE rules and reward normalisation (Eq. 14-16):
    Δμ_ik = α_μ ε (r⁺ − r⁻)/(2m − r⁺ − r⁻),  Δσ_ik = α_σ f (ε² − σ_ik²)/σ_ik,  Δπ_ik = α_π f,
    with f = ((r⁺ + r⁻)/2 − b)/(m − b); π is then renormalised. Rewards are maximised.
    The default learning rates are the paper's "standard" values (Figs. 3/4).

    Example::

        s = jpgpe.SysMPGPE(200, (-5.12, 5.12), lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625)
        res = jpgpe.optimize(s, jpgpe.tasks.rastrigin.rastrigin, jax.random.key(0),
                             num_evaluations=200_000, num_runs=100)

    Args:
      num_params: n.
      init_interval: ``(low, high)``: K means at the centers of K equal cells, σ = cell/√2.
      num_components: K (the paper uses 10).
      num_pairs: symmetric pairs per update (1 = the paper); population ``(2·num_pairs, n)``.
      lr_mu, lr_sigma, lr_pi: α_μ, α_σ, α_π.
      **kwargs: other options of :class:`~jpgpe.mixture_pgpe.MixturePGPE`: ``normalize``,
        ``max_reward`` (known maximum m; default: best seen), ``max_reward_decay`` (1: m is
        the best seen; below 1 a decaying running maximum), ``baseline_decay`` (0.9),
        ``baseline_update`` (``"after"``: the factors use the old baseline; ``"before"``),
        ``optimizer`` (optax; default the paper's plain step), ``init_std``, ``min_std``,
        ``min_weight``, ``sigma_positive_only``, ``min_factor``, ``dtype``.

    Attributes:
      population_size: 2 · num_pairs evaluations per update.
    """

    def __init__(self, num_params, init_interval=(-1.0, 1.0), *, num_components=10,
                 num_pairs=1, lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1, **kwargs):
        super().__init__(
            num_params, init_interval, num_components=num_components, sampling="symmetric",
            num_pairs=num_pairs, lr_mu=lr_mu, lr_sigma=lr_sigma, lr_pi=lr_pi, **kwargs,
        )
