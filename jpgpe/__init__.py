"""jpgpe: PGPE and Multimodal PGPE as pure, batched JAX strategies.

jpgpe maximises reward, like the paper (Sehnke, Graves, Osendorfer, Schmidhuber,
"Multimodal Parameter-exploring Policy Gradients"); minimise with
``optimize(..., maximize=False)``.

Strategies (each ``init / ask / tell``, jit- and vmap-able):
  PGPE      one Gaussian per parameter, symmetric or baseline sampling (Sec. II-B, E, F)
  MPGPE     mixture of Gaussians, baseline sampling, exact responsibilities (Sec. II-C, Eq. 11, 17)
  SysMPGPE  simplified mixture with symmetric sampling (Sec. II-D, F, Eq. 13-16)
  ES        the (mu, lambda)-ES with self-adaptive mutation strengths the paper compares with

The loop: :func:`optimize` (``lax.scan`` over updates, ``vmap`` over runs), in
:mod:`jpgpe.loop`. The paper's settings: :mod:`jpgpe.presets`.
"""
from . import distributions, kernels, loop, normalization, optimizers, presets, tasks, tuning
from . import rl
from .checkpoint import CheckpointError
from .distributions import Mixture
from .es import ES, ESHyperparams, ESState
from .loop import OptimizeResult, optimize, optimize_together
from .mixture_pgpe import MixtureHyperparams, MixturePGPE, MixtureState
from .mpgpe import MPGPE
from .optimizers import clipup
from .pgpe import PGPE
from .sys_mpgpe import SysMPGPE

__version__ = "0.2.0"

#: every strategy, by name
STRATEGIES = dict(presets.ALGORITHMS)

__all__ = [
    "PGPE", "MPGPE", "SysMPGPE", "ES", "MixturePGPE", "Mixture", "MixtureHyperparams",
    "MixtureState", "ESHyperparams", "ESState", "OptimizeResult", "optimize",
    "optimize_together", "clipup",
    "CheckpointError", "distributions", "kernels", "loop", "normalization", "optimizers",
    "presets", "rl", "tasks", "tuning", "STRATEGIES",
]
