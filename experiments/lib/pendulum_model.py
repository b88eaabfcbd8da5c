"""The pendulum model of Figs. 7 and 8: their shared command-line options and metadata.

``--model`` names a variant of the registered Fig. 7 map
(``experiments.paper.PENDULUM_MODELS``: ``pybrain``, the author's PyBrain pendulum, by
default; ``ours``, the project's pole); ``--steps`` and ``--damping`` change that model's
own values.
"""
from __future__ import annotations

from experiments import paper
from experiments.lib import cli


def add_options(p, simulator: str = "analytic") -> None:
    """``--model``, ``--simulator``, ``--steps`` and ``--damping`` (Figs. 7 and 8)."""
    models = ", ".join(f"{k} ({v})" for k, v in paper.PENDULUM_MODELS.items())
    p.add_argument("--model", choices=tuple(paper.PENDULUM_MODELS),
                   default=paper.DEFAULT_PENDULUM_MODEL,
                   help=f"the pendulum, a variant of the Fig. 7 map: {models} "
                        f"(default {paper.DEFAULT_PENDULUM_MODEL})")
    p.add_argument("--simulator", choices=("analytic", "mjx"), default=simulator)
    p.add_argument("--steps", type=cli.positive_int, default=None,
                   help="episode length (default: the model's)")
    p.add_argument("--damping", type=float, default=None,
                   help="viscous joint damping (default: the model's)")


def task(args, **extra):
    """The pendulum of ``args.model`` with the options given on the command line."""
    given = dict(num_steps=args.steps, damping=args.damping, **extra)
    return paper.pendulum_task(args.model, simulator=args.simulator,
                               **{k: v for k, v in given.items() if v is not None})


#: the recorded task fields that rebuild the pendulum (keyword arguments of ``Pendulum``)
SETTINGS = ("pole", "torque_ratio", "damping", "coulomb", "num_steps", "dt", "angle_scale",
            "velocity_scale")


def record(args, pendulum) -> dict:
    """The metadata record of the model's task ``pendulum``."""
    fields = SETTINGS + ("u_max", "simulator")
    return {"model": args.model, "variant": paper.PENDULUM_MODELS[args.model],
            **{name: getattr(pendulum, name) for name in fields},
            "dtype": pendulum.dtype.name}


def settings(recorded: dict) -> dict:
    """The ``Pendulum`` keyword arguments of a :func:`record` (of an older record: those it
    has, which describe our pole)."""
    return {name: recorded[name] for name in SETTINGS if name in recorded}
