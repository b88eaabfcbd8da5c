"""Flax (linen and nnx) and Equinox modules as jpgpe policies.

Each adapter splits a module into the arrays a strategy searches and the rest, held fixed,
and returns a :class:`~.policies.FunctionPolicy` whose ``apply`` puts them back together
and calls the module on one observation. The module's output is the action as it is: end
the module with ``tanh`` (and a scale) if the environment wants a bounded action. Flax and
Equinox are imported only when an adapter is called.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from .policies import FunctionPolicy


def _require(module_name: str, package: str):
    import importlib

    try:
        return importlib.import_module(module_name)
    except ImportError as err:
        raise ImportError(f"this adapter needs {package}: pip install {package}") from err


def from_flax(module, example_obs, *, key=None) -> FunctionPolicy:
    """A policy of a flax module: ``linen`` (searching its ``"params"`` collection, other
    collections fixed at ``module.init(key, example_obs)``) or ``nnx`` (searching its
    ``nnx.Param`` state, other state fixed as it is now).

    ``example_obs``: one observation ``(obs_size,)``; it sets the policy's ``obs_size``
    and, for linen, initialises the module (``key`` default ``PRNGKey(0)``).
    """
    example_obs = jnp.asarray(example_obs)
    if example_obs.ndim != 1:
        raise ValueError(f"example_obs must be one observation (obs_size,), got shape "
                         f"{example_obs.shape}")
    linen = _require("flax.linen", "flax")
    nnx = _require("flax.nnx", "flax")
    if isinstance(module, linen.Module):
        variables = module.init(jax.random.PRNGKey(0) if key is None else key, example_obs)
        params = variables["params"]
        fixed = {name: value for name, value in variables.items() if name != "params"}

        def apply_fn(p, obs):
            return module.apply({**fixed, "params": p}, obs)
    elif isinstance(module, nnx.Module):
        graphdef, params, fixed = nnx.split(module, nnx.Param, ...)

        def apply_fn(p, obs):
            return nnx.merge(graphdef, p, fixed)(obs)
    else:
        raise TypeError(f"module must be a flax.linen.Module or flax.nnx.Module, got "
                        f"{type(module).__name__}")
    return _policy(apply_fn, params, example_obs)


def from_equinox(module, example_obs) -> FunctionPolicy:
    """A policy of an Equinox module: its inexact (floating) arrays are searched
    (``eqx.partition(module, eqx.is_inexact_array)``), everything else is fixed.

    ``example_obs``: one observation ``(obs_size,)``; it sets the policy's ``obs_size``.
    """
    eqx = _require("equinox", "equinox")
    example_obs = jnp.asarray(example_obs)
    if example_obs.ndim != 1:
        raise ValueError(f"example_obs must be one observation (obs_size,), got shape "
                         f"{example_obs.shape}")
    if not isinstance(module, eqx.Module):
        raise TypeError(f"module must be an equinox.Module, got {type(module).__name__}")
    params, static = eqx.partition(module, eqx.is_inexact_array)

    def apply_fn(p, obs):
        return eqx.combine(p, static)(obs)

    return _policy(apply_fn, params, example_obs)


def _policy(apply_fn, params, example_obs) -> FunctionPolicy:
    """A FunctionPolicy with ``obs_size`` from ``example_obs`` and ``action_size`` from the
    module's output on it (by ``jax.eval_shape``)."""
    out = jax.eval_shape(apply_fn, params, example_obs)
    if not isinstance(out, jax.ShapeDtypeStruct) or out.ndim != 1:
        shape = getattr(out, "shape", type(out).__name__)
        raise ValueError(f"the module must map one observation {example_obs.shape} to one "
                         f"action vector (action_size,), got {shape}")
    return FunctionPolicy(apply_fn, params, obs_size=int(example_obs.shape[0]),
                          action_size=int(out.shape[0]))
