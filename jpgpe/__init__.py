"""jpgpe: PGPE and Multimodal PGPE as pure, batched JAX strategies.

jpgpe maximises reward, like the paper (Sehnke, Graves, Osendorfer, Schmidhuber,
"Multimodal Parameter-exploring Policy Gradients"); minimise with
``optimize(..., maximize=False)``.

Strategies (each ``init / ask / tell / center``, jit- and vmap-able; :mod:`jpgpe.strategies`):
  PGPE      one Gaussian per parameter, symmetric pairs (Sec. II-B, F)
  MPGPE     mixture of Gaussians, baseline sampling, exact responsibilities (Sec. II-C, Eq. 11, 17)
  SysMPGPE  simplified mixture with symmetric sampling (Sec. II-D, F, Eq. 13-16)
  ES        the (mu, lambda)-ES with self-adaptive mutation strengths the paper compares with

Every strategy is registered (:func:`register`, :func:`registered`); post-step transforms
of the mixture: :mod:`jpgpe.transforms`; the adaptive π step (an option, in no default):
:func:`adaptive_pi` (:mod:`jpgpe.adaptive`). The loop: :func:`optimize` (``lax.scan`` over
updates, ``vmap`` over runs), in :mod:`jpgpe.loop`. Pytree parameters (a flax or equinox
params dict): :func:`pytree` (:mod:`jpgpe.pytrees`).
"""
from . import distributions, normalization, platforms, strategies, transforms, updates
from . import loop, presets, pytrees, rl, tasks
from . import adaptive
from .adaptive import AdaptivePi, AdaptiveState, adaptive_pi
from .checkpoint import CheckpointError
from .distributions import Mixture
from .loop import OptimizeResult, optimize, optimize_together
from .pytrees import PytreeStrategy, pytree
from .strategies import (ES, MPGPE, PGPE, ESHyperparams, ESState, MixtureHyperparams,
                         MixturePGPE, MixtureState, SysMPGPE)
from .strategy import Strategy, register, registered

__version__ = "1.5.0"

#: every registered strategy class, by name (a snapshot at import; :func:`registered` is live)
STRATEGIES = {name: entry.cls for name, entry in registered().items()}
globals().update(STRATEGIES)  # a strategy module added to jpgpe/strategies/ is jpgpe.<Name>

__all__ = [
    "PGPE", "MPGPE", "SysMPGPE", "ES", "MixturePGPE", "Mixture", "MixtureHyperparams",
    "MixtureState", "ESHyperparams", "ESState", "OptimizeResult", "optimize",
    "optimize_together", "Strategy", "register", "registered", "pytree", "PytreeStrategy",
    "CheckpointError", "distributions", "updates", "loop", "normalization",
    "presets", "pytrees", "rl", "strategies", "tasks", "transforms", "platforms", "STRATEGIES",
    "adaptive", "adaptive_pi", "AdaptivePi", "AdaptiveState",
]
__all__ += [name for name in STRATEGIES if name not in __all__]
