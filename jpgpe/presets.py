"""The algorithms' names: one spelling in code, the paper's in display, one in file names.

The registered class names (:func:`jpgpe.registered`: ``"PGPE"``, ``"MPGPE"``,
``"SysMPGPE"``, ``"ES"``, and any strategy registered later) are the one spelling used in code, on command lines and as dictionary keys; :func:`label` gives
the paper's display name (``"SyS-MPGPE"``) and :func:`slug` the file-name stem
(``"sys_mpgpe"``). :func:`algorithm_name` accepts either of those spellings too and returns
the canonical one.

The paper's experimental setup (step sizes, sizes per figure, the protocol builder) lives
with the experiments, in ``experiments/paper.py``.
"""
from __future__ import annotations

from types import MappingProxyType

from . import strategies  # noqa: F401 - registers every strategy
from .strategy import registered

#: canonical name -> class of the library's strategies (a snapshot of :func:`jpgpe.registered`
#: at import)
ALGORITHMS = MappingProxyType({name: entry.cls for name, entry in registered().items()})


def algorithm_name(text: str) -> str:
    """The canonical name for any spelling (``"SyS-MPGPE"``, ``"sys_mpgpe"``, ``"SysMPGPE"``)."""
    key = str(text).strip().lower().replace("-", "").replace("_", "")
    for name in registered():
        if name.lower() == key:
            return name
    raise ValueError(f"unknown algorithm {text!r}; allowed: {', '.join(registered())}")


def label(name: str) -> str:
    """The paper's display name of an algorithm (``"SyS-MPGPE"``)."""
    return registered()[algorithm_name(name)].label


def slug(name: str) -> str:
    """The file-name stem of an algorithm (``"sys_mpgpe"``)."""
    return registered()[algorithm_name(name)].slug
