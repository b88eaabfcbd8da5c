"""The Fig. 7 map's design: its variants, algorithms, cell keys and result files.

Every module of the map (:mod:`.fig7_map` and its ``_run``, ``_report``, ``_plots``, ``_mjx``
and ``_slice`` parts) takes these from here, so none imports another for them. The design is
the registered one (docs/research/fig7_map.md): 32 variants = pole {PyBrain box, ours} x
friction {none, viscous 0.01, viscous 0.1, Coulomb 0.05} x input scaling {raw, PyBrain} x
episode length {1001, 2000}, the motor in each (pole, friction)'s 3-reversal band, and five
algorithm cells per variant, PGPE and SyS-MPGPE with K in {2, 3, 5, 10}. The variants are
defined in :mod:`experiments.paper` (``fig7_variants``; the Fig. 7/8 scripts' ``--model``
runs two of them) and re-exported here as :func:`design`.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jpgpe.tasks.pendulum import traced_constants as tc

from experiments.paper import FIG7_PYBRAIN_VARIANT as PYBRAIN_VARIANT
from experiments.paper import fig7_variants as design

#: (algorithm, K) in registration order; cell index = variant index * 5 + algorithm index
ALGORITHMS = (("PGPE", 1), ("SysMPGPE", 2), ("SysMPGPE", 3), ("SysMPGPE", 5), ("SysMPGPE", 10))
#: a result folder's runs (per run arrays) and its description (variants, timing, command)
RUNS_FILE = "runs.npz"
META_FILE = "meta.json"
#: a result folder's MuJoCo MJX cross-check (:mod:`.fig7_map_mjx`)
MJX_CHECK_FILE = "mjx_check.json"


def group_key(name: str, k: int) -> str:
    """The key of an algorithm cell in files and tables: ``pgpe``, ``sys_mpgpe_k2``, ..."""
    return "pgpe" if name == "PGPE" else f"sys_mpgpe_k{k}"


#: the algorithm cells' keys, in registration order
GROUPS = tuple(group_key(name, k) for name, k in ALGORITHMS)


def select(spec: str) -> list[dict]:
    """The variants ``spec`` names: ``all``, ``pybrain`` (the PyBrain variant) or a comma
    list of indices."""
    variants = design()
    if spec == "all":
        return variants
    if spec == "pybrain":
        return [v for v in variants if v["name"] == PYBRAIN_VARIANT]
    return [variants[int(i)] for i in spec.split(",") if i]


def constants(v: dict) -> tc.Variant:
    """The traced-constants :class:`~jpgpe.tasks.pendulum.traced_constants.Variant` of a
    design variant."""
    return tc.make_variant(v["pole"], v["u_max"], damping=v["damping"], coulomb=v["coulomb"],
                           scaling=v["scaling"], num_steps=v["num_steps"])


def read_runs(folder) -> dict:
    """The per-run arrays of a result folder."""
    return dict(np.load(Path(folder) / RUNS_FILE))


def read_meta(folder) -> dict:
    """The description of a result folder (its variants first)."""
    return json.loads((Path(folder) / META_FILE).read_text())
