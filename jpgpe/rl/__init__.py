"""Policy search on environments: policies as pytrees, environments, and the task tying them.

* :mod:`.policies`: :class:`LinearPolicy`, :class:`MLPPolicy`, :class:`FunctionPolicy`
  (``init``, ``apply``, ``num_params``, ``flatten``, ``unflatten``);
* :mod:`.adapters`: :func:`from_flax`, :func:`from_equinox`;
* :mod:`.envs`: the MJX / Brax / Playground protocol, :func:`check_env`,
  :func:`from_playground`;
* :mod:`.running_stats`: observation statistics (Welford, pairwise merge);
* :mod:`.rollout`: one episode, a ``lax.scan`` over time;
* :mod:`.task`: :class:`EnvTask`, the fitness (``init_state`` / ``evaluate``);
* :mod:`.pendulum`: :func:`paper_policy`, :func:`pendulum_task` (imported on first use).

Nothing here imports MuJoCo Playground, flax or equinox until a function that needs them
is called.
"""
import importlib

from .adapters import from_equinox, from_flax
from .envs import EnvSpec, check_env, from_playground, observation
from .policies import FunctionPolicy, LinearPolicy, MLPPolicy, Policy
from .running_stats import RunningStats
from .task import EnvTask

_LAZY = {"paper_policy": "pendulum", "pendulum_task": "pendulum"}

__all__ = [
    "Policy", "LinearPolicy", "MLPPolicy", "FunctionPolicy", "from_flax", "from_equinox",
    "EnvSpec", "check_env", "observation", "from_playground", "RunningStats", "EnvTask",
    "paper_policy", "pendulum_task",
]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
