"""The Fig. 7 map's design: its variants, algorithms, cell keys and result files.

Every module of the map (:mod:`.fig7_map` and its ``_run``, ``_report``, ``_plots``, ``_mjx``
and ``_slice`` parts) takes these from here, so none imports another for them. The design is
the registered one (docs/research/fig7_map.md): 32 variants = pole {PyBrain box, ours} x
friction {none, viscous 0.01, viscous 0.1, Coulomb 0.05} x input scaling {raw, PyBrain} x
episode length {1001, 2000}, the motor in each (pole, friction)'s 3-reversal band, and five
algorithm cells per variant, PGPE and SyS-MPGPE with K in {2, 3, 5, 10}.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jpgpe.tasks.pendulum import traced_constants as tc
from jpgpe.tasks.pendulum.physics import torque_limit

#: (algorithm, K) in registration order; cell index = variant index * 5 + algorithm index
ALGORITHMS = (("PGPE", 1), ("SysMPGPE", 2), ("SysMPGPE", 3), ("SysMPGPE", 5), ("SysMPGPE", 10))
#: friction level -> (viscous b in N m s, Coulomb bound in N m)
FRICTIONS = {"none": (0.0, 0.0), "viscous0.01": (0.01, 0.0), "viscous0.1": (0.1, 0.0),
             "coulomb0.05": (0.0, 0.05)}
#: the PyBrain pole's motor per friction level: midpoints of the 3-reversal bands (N m)
PYBRAIN_MOTOR = {"none": 0.203, "viscous0.01": 0.222, "viscous0.1": 0.424, "coulomb0.05": 0.253}
POINT_MOTOR = torque_limit(0.25)
PYBRAIN_VARIANT = "pybrain/coulomb0.05/pybrain/T1001"
CURRENT_VARIANT = "point/viscous0.01/raw/T2000"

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


def design() -> list[dict]:
    """The 32 registered variants in registration order (pole, friction, scaling, T)."""
    out = []
    for pole in ("pybrain", "point"):
        for friction, (b, f) in FRICTIONS.items():
            for scaling in ("raw", "pybrain"):
                for steps in (1001, 2000):
                    u = PYBRAIN_MOTOR[friction] if pole == "pybrain" else POINT_MOTOR
                    out.append(dict(index=len(out), name=f"{pole}/{friction}/{scaling}/T{steps}",
                                    pole=pole, friction=friction, scaling=scaling,
                                    num_steps=steps, u_max=u, damping=b, coulomb=f))
    return out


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
