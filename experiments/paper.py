"""The paper's experimental setup, defined once: step sizes, sizes and protocol per figure.

Every figure script, study, benchmark, notebook and test that wants "the paper's Fig. 2
SyS-MPGPE" builds it from here::

    from experiments import paper
    fig = paper.FIGURES["fig2"]
    strategy = paper.build("SysMPGPE", fig.num_params, fig.interval, **fig.rates["SysMPGPE"])

Algorithm names are the library's (:mod:`jpgpe.presets`). Each :class:`Figure` also holds
the paper-size values of its script's own options (``options``, e.g. Fig. 7's pairs of the
``big`` protocol) and the sizes of its ``--quick`` version (``quick``), so that the
experiments, notebooks and tests share them.
"""
from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType
from typing import Mapping

from jpgpe.presets import ALGORITHMS, algorithm_name
from jpgpe.tasks.pendulum import physics

# ---------------------------------------------------------------------- step sizes
#: the paper's "standard" meta-parameters (Figs. 3, 4): α_μ = α_σ = 0.2, α_π = 0.1
STANDARD_RATES = MappingProxyType(dict(lr_mu=0.2, lr_sigma=0.2, lr_pi=0.1))
#: Fig. 2: α_μ = α_σ = 0.0125, α_π = 0.00625 (PGPE, SyS-MPGPE)
FIG2_RATES = MappingProxyType(dict(lr_mu=0.0125, lr_sigma=0.0125, lr_pi=0.00625))
#: Fig. 2: MPGPE at twice the step sizes
FIG2_MPGPE_RATES = MappingProxyType(dict(lr_mu=0.025, lr_sigma=0.025, lr_pi=0.0125))
#: Fig. 7 (pendulum): α_μ = 0.05, α_σ = α_π = 0.025
FIG7_RATES = MappingProxyType(dict(lr_mu=0.05, lr_sigma=0.025, lr_pi=0.025))
#: Fig. 5's grid: α_μ = α_σ values, and α_π as multiples of α_μ
FIG5_LRS = (0.00625, 0.0125, 0.025, 0.05, 0.1, 0.2)
FIG5_PI_RATIOS = (0.5, 1.0)
#: Fig. 3/4's search over ES populations (μ, λ)
ES_POPULATIONS = ((6, 36), (15, 100), (30, 200), (60, 360), (150, 1000), (300, 2000),
                  (600, 3600))
#: mixture components per parameter of MPGPE and SyS-MPGPE (all figures)
NUM_COMPONENTS = 10
#: the σ/π factor floor of the original author's mixture code, which the figures keep (the
#: constructors' default: no floor with symmetric sampling, docs/research/defaults.md)
PAPER_MIN_FACTOR = -1.0


#: Fig. 6: α_μ = α_σ at 20 dimensions (halved per factor 10 of n)
FIG6_LR20 = 0.025


def fig6_rates(num_params: int, lr20: float = FIG6_LR20) -> dict[str, float]:
    """Fig. 6's step sizes at n dimensions: α_μ = α_σ = lr20 · 0.5^log10(n/20), α_π = α_μ/2."""
    lr = lr20 * 0.5 ** math.log10(num_params / 20.0)
    return dict(lr_mu=lr, lr_sigma=lr, lr_pi=lr / 2.0)


def rates_for(name: str, rates: Mapping[str, float]) -> dict[str, float]:
    """The step sizes that apply to an algorithm (PGPE has no α_π; the ES none of these)."""
    name = algorithm_name(name)
    if name == "ES":
        return {}
    if name == "PGPE":
        return {k: v for k, v in rates.items() if k != "lr_pi"}
    return dict(rates)


def build(name: str, num_params: int, interval, *, num_pairs: int = 1, **kwargs):
    """A strategy in the paper's protocol: one pair (or one sample) per update, K = 10.

    ``kwargs`` go to the constructor (step sizes, ES population, ...); ``lr_pi`` is dropped
    for PGPE, which has no mixture weights. The PGPE family's factor floor is the paper's
    (:data:`PAPER_MIN_FACTOR`) unless ``min_factor`` is given.
    """
    name = algorithm_name(name)
    cls = ALGORITHMS[name]
    if name != "ES":
        kwargs.setdefault("min_factor", PAPER_MIN_FACTOR)
    if name == "PGPE":
        kwargs.pop("lr_pi", None)
        return cls(num_params, interval, num_pairs=num_pairs, **kwargs)
    if name == "SysMPGPE":
        kwargs.setdefault("num_components", NUM_COMPONENTS)
        return cls(num_params, interval, num_pairs=num_pairs, **kwargs)
    if name == "MPGPE":
        kwargs.setdefault("num_components", NUM_COMPONENTS)
        return cls(num_params, interval, num_samples=num_pairs, **kwargs)
    return cls(num_params, interval, **kwargs)


# ---------------------------------------------------------------------- figures
@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure's protocol at the paper's size.

    Attributes:
      name: ``"fig2"`` ... ``"fig8"``.
      task: ``"rastrigin"`` or ``"pendulum"``.
      maximize: the direction of the search.
      num_params: n (the first of ``dims`` for Fig. 6).
      interval: the initial search interval of every parameter.
      runs, evaluations, log_points: independent runs, budget per run, curve points.
      rates: algorithm name -> step sizes.
      options: the paper-size values of the figure's own command-line options.
      quick: the sizes of the figure's ``--quick`` version (command-line option -> value).
    """

    name: str
    task: str
    maximize: bool
    num_params: int
    interval: tuple[float, float]
    runs: int
    evaluations: int
    log_points: int
    rates: Mapping[str, Mapping[str, float]]
    options: Mapping[str, object] = dataclasses.field(default_factory=dict)
    quick: Mapping[str, object] = dataclasses.field(default_factory=dict)

    def __post_init__(self):  # read-only, like the module's other tables
        for field in ("options", "quick"):
            object.__setattr__(self, field, MappingProxyType(dict(getattr(self, field))))

    def strategy(self, name: str, *, num_params: int | None = None, **overrides):
        """The figure's strategy ``name`` at its step sizes (``overrides`` win).

        ``num_params`` replaces the figure's n (e.g. a smaller Rastrigin under --quick).
        """
        name = algorithm_name(name)
        kwargs = {**rates_for(name, self.rates.get(name, {})), **overrides}
        n = self.num_params if num_params is None else num_params
        return build(name, n, self.interval, **kwargs)


RASTRIGIN_INTERVAL = (-5.12, 5.12)
PENDULUM_INTERVAL = (-20.0, 20.0)
_STANDARD = {name: STANDARD_RATES for name in ("PGPE", "SysMPGPE", "MPGPE")}
#: Fig. 6's dimensions
FIG6_DIMS = (20, 200, 2000)
#: Figs. 3/4: the ES recombinations searched, and the runs per ES setting of the search
ES_RECOMBINATIONS = ("none", "intermediate")
ES_SEARCH_RUNS = 10
#: Figs. 7/8: our pole's episode length, and a run *balances* when its return (steps in the
#: zone) is at least this fraction of the episode
PENDULUM_STEPS = 2000
BALANCE_FRACTION = 0.25
#: Fig. 8: the velocity weight of the (bias, angle) slice on our pole
FIG8_OMEGA_WEIGHT = 25.0

# ---------------------------------------------------------------------- Figs. 7/8: models
# The registered Fig. 7 map's variant design (docs/research/fig7_map.md §2): pole {PyBrain
# box, ours} x friction x input scaling {raw, PyBrain} x episode length {1001, 2000}, the
# motor in each (pole, friction)'s 3-reversal band. The map (experiments.studies.fig7_design)
# and the Fig. 7/8 scripts (their --model) both take the variants from here.

#: friction level -> (viscous b in N m s, Coulomb bound in N m)
FIG7_FRICTIONS = MappingProxyType({"none": (0.0, 0.0), "viscous0.01": (0.01, 0.0),
                                   "viscous0.1": (0.1, 0.0),
                                   "coulomb0.05": (0.0, physics.PYBRAIN_COULOMB)})
#: the PyBrain pole's motor per friction level: midpoints of the 3-reversal bands (N m)
FIG7_PYBRAIN_MOTORS = MappingProxyType({"none": 0.203, "viscous0.01": 0.222,
                                        "viscous0.1": 0.424,
                                        "coulomb0.05": physics.PYBRAIN_U_MAX})
#: our pole's motor at every friction level: r = 0.25
FIG7_POINT_MOTOR = physics.torque_limit(0.25)
#: the variant closest to the paper and the author's code, and our own task
FIG7_PYBRAIN_VARIANT = "pybrain/coulomb0.05/pybrain/T1001"
FIG7_CURRENT_VARIANT = "point/viscous0.01/raw/T2000"


def fig7_variants() -> list[dict]:
    """The map's 32 registered variants in registration order (pole, friction, scaling, T)."""
    out = []
    for pole in ("pybrain", "point"):
        for friction, (b, f) in FIG7_FRICTIONS.items():
            for scaling in ("raw", "pybrain"):
                for steps in (1001, 2000):
                    u = FIG7_PYBRAIN_MOTORS[friction] if pole == "pybrain" else FIG7_POINT_MOTOR
                    out.append(dict(index=len(out), name=f"{pole}/{friction}/{scaling}/T{steps}",
                                    pole=pole, friction=friction, scaling=scaling,
                                    num_steps=steps, u_max=u, damping=b, coulomb=f))
    return out


def reversal_band(pole: str, friction: str, reversals: int = 3,
                  tol: float = 1e-9) -> tuple[float, float]:
    """The motor torques u_max (N m) at which a full-torque bang-bang pump of ``pole`` with
    the map's ``friction`` level needs exactly ``reversals`` velocity reversals before the
    reward zone (:func:`~jpgpe.tasks.pendulum.physics.pumping_reversals`): the band's ends by
    bisection to ``tol``, outwards from the map's motor towards half and twice it (the Fig. 7
    map's model analysis, docs/research/fig7_map.md §1)."""
    p = physics.POLES[pole]
    damping, coulomb = FIG7_FRICTIONS[friction]
    motor = FIG7_PYBRAIN_MOTORS[friction] if pole == "pybrain" else FIG7_POINT_MOTOR

    def inside(u):
        return reversals == physics.pumping_reversals(
            u, inertia=p.inertia, gravity_torque=p.gravity_torque, damping=damping,
            coulomb=coulomb)

    def edge(outer):
        inner = motor
        if not inside(inner) or inside(outer):
            raise ValueError(f"no band of {reversals} reversals between {inner} and {outer}")
        while abs(outer - inner) > tol:
            mid = (inner + outer) / 2
            inner, outer = (mid, outer) if inside(mid) else (inner, mid)
        return inner

    return edge(motor / 2), edge(2 * motor)


#: Figs. 7/8's ``--model`` -> the map variant it simulates. The default, ``pybrain``, is the
#: author's PyBrain pendulum, the one variant of 32 where the map reproduced Fig. 7's
#: contrast (SyS-MPGPE K = 10 26/30, K = 5 21/30, PGPE 0/30); ``ours`` is the project's
#: pole (0/30 for every method).
PENDULUM_MODELS = MappingProxyType({"pybrain": FIG7_PYBRAIN_VARIANT,
                                    "ours": FIG7_CURRENT_VARIANT})
DEFAULT_PENDULUM_MODEL = "pybrain"
#: Fig. 8's velocity weight per model: ours the registered slice's; PyBrain's the median
#: w_omega of the map's balancing SyS-MPGPE K = 10 final centres on that model (26 of 30,
#: results/fig7_map/cpu_pybrain_r30; at w_omega = 25 no cell of that model balances)
FIG8_OMEGA_WEIGHTS = MappingProxyType({"pybrain": 35.46, "ours": FIG8_OMEGA_WEIGHT})


def pendulum_variant(model: str) -> dict:
    """The map variant of a Fig. 7/8 model (a key of :data:`PENDULUM_MODELS`)."""
    name = PENDULUM_MODELS[model]
    return next(v for v in fig7_variants() if v["name"] == name)


def pendulum_task(model: str, **overrides):
    """The :class:`~jpgpe.tasks.pendulum.Pendulum` of a model's map variant; ``overrides``
    (simulator, num_steps, damping, ...) go to the constructor."""
    from jpgpe.tasks.pendulum import Pendulum
    from jpgpe.tasks.pendulum.traced_constants import SCALINGS

    v = pendulum_variant(model)
    angle_scale, velocity_scale = SCALINGS[v["scaling"]]
    ratio = v["u_max"] / physics.POLES[v["pole"]].gravity_torque
    settings = dict(pole=v["pole"], torque_ratio=ratio,
                    damping=v["damping"], coulomb=v["coulomb"], num_steps=v["num_steps"],
                    angle_scale=angle_scale, velocity_scale=velocity_scale)
    return Pendulum(**{**settings, **overrides})

_QUICK_RASTRIGIN = dict(runs=4, evaluations=20_000, log_points=50, dims=20)
_QUICK_ES = dict(_QUICK_RASTRIGIN, search_runs=2, es_populations=((6, 36), (30, 200)))
_ES_OPTIONS = dict(search_runs=ES_SEARCH_RUNS, es_populations=ES_POPULATIONS,
                   es_recombination=ES_RECOMBINATIONS)

FIGURES = MappingProxyType({
    "fig2": Figure("fig2", "rastrigin", True, 200, RASTRIGIN_INTERVAL, 100, 200_000, 200,
                   {"SysMPGPE": FIG2_RATES, "PGPE": FIG2_RATES, "MPGPE": FIG2_MPGPE_RATES},
                   quick=_QUICK_RASTRIGIN),
    "fig3": Figure("fig3", "rastrigin", False, 200, RASTRIGIN_INTERVAL, 100, 200_000, 200,
                   _STANDARD, options=_ES_OPTIONS, quick=_QUICK_ES),
    "fig4": Figure("fig4", "rastrigin", True, 200, RASTRIGIN_INTERVAL, 100, 200_000, 200,
                   _STANDARD, options=_ES_OPTIONS, quick=_QUICK_ES),
    "fig5": Figure("fig5", "rastrigin", True, 200, RASTRIGIN_INTERVAL, 100, 200_000, 200,
                   {"SysMPGPE": FIG2_RATES}, options=dict(lr=FIG5_LRS, lr_pi=FIG5_PI_RATIOS),
                   quick=dict(_QUICK_RASTRIGIN, runs=3, lr=(0.0125, 0.05, 0.2), lr_pi=(0.5,))),
    "fig6": Figure("fig6", "rastrigin", True, 20, RASTRIGIN_INTERVAL, 100, 400_000, 500,
                   {"SysMPGPE": fig6_rates(20)},
                   options=dict(dims=FIG6_DIMS, lr20=FIG6_LR20, budget_growth=8.0),
                   quick=dict(runs=4, evaluations=200_000, log_points=50, dims=(5, 10, 20),
                              budget_growth=4.0)),
    "fig7": Figure("fig7", "pendulum", True, 3, PENDULUM_INTERVAL, 10, 100_000, 200,
                   {"SysMPGPE": FIG7_RATES, "PGPE": FIG7_RATES},
                   options=dict(big_pairs=1000, big_evaluations=500_000),
                   quick=dict(runs=3, evaluations=400, big_pairs=20, big_evaluations=800,
                              steps=200, log_points=10)),
    "fig8": Figure("fig8", "pendulum", True, 3, PENDULUM_INTERVAL, 1, 1, 1, {},
                   options=dict(grid=256),
                   quick=dict(grid=24, steps=200)),
})
