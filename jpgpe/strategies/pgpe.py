"""PGPE with one Gaussian per parameter (Sec. II-B), symmetric (II-F) or baseline (II-E)."""
from __future__ import annotations

import dataclasses

from ..strategy import register
from .baseline import MPGPE
from .symmetric import SysMPGPE

_SAMPLINGS = ("symmetric", "baseline")


@register(label="PGPE", slug="pgpe",
          examples={"": dict(num_pairs=3), "baseline": dict(sampling="baseline", num_samples=3)})
@dataclasses.dataclass(frozen=True, repr=False, init=False)
class PGPE(SysMPGPE):
    """Policy Gradients with Parameter-based Exploration (Sehnke et al., 2010).

    One Gaussian N(μ_i, σ_i²) per parameter: the K = 1 case of the symmetric-pairs
    estimator (:class:`jpgpe.SysMPGPE`). Rewards are maximised.

    Args:
      num_params: n, the length of the parameter vector.
      init_interval: ``(low, high)``: μ starts at its centre, σ at its width/√12.
      num_pairs: symmetric pairs per update (default 1); population ``(2·num_pairs, n)``,
        rows p and P + p are μ ± ε.
      lr_mu, lr_sigma: α_μ, α_σ.
      sampling: ``"symmetric"`` (Eq. 14-16, default) or ``"baseline"`` (Eq. 12, 17): the
        latter returns ``jpgpe.MPGPE(num_components=1, num_samples=...)``, which is PGPE
        with baseline sampling.
      num_samples: samples per update with ``sampling="baseline"`` (default 1).
      **kwargs: max_reward, min_factor, sigma_positive_only, init_std (see
        :class:`~jpgpe.strategies.mixture.MixturePGPE`).
    """

    num_components: int = dataclasses.field(default=1, kw_only=True)
    lr_pi: float = dataclasses.field(default=1.0, kw_only=True, repr=False)

    def __new__(cls, num_params=None, init_interval=(-1.0, 1.0), *, sampling="symmetric",
                num_samples=None, **kwargs):
        _check_kwargs(kwargs)
        if sampling not in _SAMPLINGS:
            raise ValueError(f"sampling must be one of {list(_SAMPLINGS)}, got {sampling!r}")
        if sampling == "baseline":
            if "num_pairs" in kwargs:
                raise ValueError("num_pairs does not apply to sampling='baseline'; use "
                                 "num_samples (single samples compared with the baseline)")
            return MPGPE(num_params, init_interval, num_components=1,
                         num_samples=1 if num_samples is None else num_samples, **kwargs)
        if num_samples is not None:
            raise ValueError("num_samples does not apply to sampling='symmetric'; use "
                             "num_pairs (population 2·num_pairs)")
        return super().__new__(cls)

    def __init__(self, num_params, init_interval=(-1.0, 1.0), *, sampling="symmetric",
                 num_samples=None, num_pairs=1, lr_mu=0.2, lr_sigma=0.2, **kwargs):
        del sampling, num_samples  # handled by __new__
        SysMPGPE.__init__(self, num_params, init_interval, num_components=1,
                          num_pairs=num_pairs, lr_mu=lr_mu, lr_sigma=lr_sigma, lr_pi=1.0,
                          **kwargs)


def _check_kwargs(kwargs) -> None:
    for name in ("lr_pi", "num_components"):
        if name in kwargs:
            raise TypeError(f"PGPE has one Gaussian per parameter: {name} does not apply "
                            "(use jpgpe.SysMPGPE or jpgpe.MPGPE for a mixture)")
