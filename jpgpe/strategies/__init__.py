"""The strategies: every module of this package defines and registers one or more.

Importing the package imports each module, so a strategy added as a new module here joins
:func:`jpgpe.registered` (and so ``jpgpe.<Name>``, :mod:`jpgpe.presets` and the contract
tests) with no other file changed.
"""
from __future__ import annotations

import importlib
import pkgutil

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")

from .baseline import MPGPE  # noqa: E402
from .es import ES, ESHyperparams, ESState  # noqa: E402
from .mixture import MixtureHyperparams, MixturePGPE, MixtureState  # noqa: E402
from .pgpe import PGPE  # noqa: E402
from .symmetric import SysMPGPE  # noqa: E402

__all__ = ["PGPE", "MPGPE", "SysMPGPE", "ES", "MixturePGPE", "MixtureHyperparams",
           "MixtureState", "ESHyperparams", "ESState"]
