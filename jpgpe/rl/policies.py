"""Policies as parameter pytrees, and the flat vectors that strategies search.

A policy maps a parameter pytree and one observation ``(obs_size,)`` to one action
``(action_size,)``; ``jax.vmap`` its ``apply`` for a batch. Every policy has

* ``init(key) -> params``: a parameter pytree;
* ``apply(params, obs) -> action`` (also ``policy(params, obs)``);
* ``num_params``: the length of the flat vector;
* ``flatten(params) -> (num_params,)`` and ``unflatten(flat) -> params``: the two views,
  through ``jax.flatten_util.ravel_pytree`` of the pytree ``init`` returns (leaves in
  ``jax.tree_util`` order). ``unflatten`` casts ``flat`` to the parameters' dtype first,
  so a float64 search still drives a float32 policy.

:class:`LinearPolicy` and :class:`MLPPolicy` squash their output with ``tanh`` and scale it
into ``[action_low, action_high]``: ``action = mid + half * tanh(z)`` with ``mid = (high +
low) / 2`` and ``half = (high - low) / 2``; for the default ``[-1, 1]`` that is ``tanh(z)``
exactly. Their ``init`` draws each kernel from ``N(0, 1 / fan_in)`` and sets biases to 0.
:class:`FunctionPolicy` wraps any ``apply_fn(params, obs)`` and an example pytree; its
output goes to the environment unchanged. Flax and Equinox modules: :mod:`.adapters`.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ..validation import positive_int


class Policy:
    """The flat-vector machinery shared by every policy; subclasses define ``init``,
    ``apply``, ``obs_size`` and ``action_size`` (``None`` where unknown)."""

    def init(self, key) -> Any:
        raise NotImplementedError

    def apply(self, params, obs) -> jax.Array:
        raise NotImplementedError

    def __call__(self, params, obs) -> jax.Array:
        return self.apply(params, obs)

    @functools.cached_property
    def _template(self):
        """``(treedef, flat dtype, unravel, num_params)`` of the pytree ``init`` returns."""
        shapes = jax.eval_shape(self.init, jax.random.PRNGKey(0))
        zeros = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes)
        for leaf in jax.tree_util.tree_leaves(zeros):
            if not jnp.issubdtype(leaf.dtype, jnp.floating):
                raise TypeError("policy parameters must be floating-point arrays, got a "
                                f"leaf of dtype {leaf.dtype}")
        flat, unravel = ravel_pytree(zeros)
        if flat.size == 0:
            raise ValueError("policy has no parameters (its pytree has no array leaves)")
        return jax.tree_util.tree_structure(zeros), flat.dtype, unravel, int(flat.size)

    @property
    def num_params(self) -> int:
        """Length of the flat parameter vector."""
        return self._template[3]

    @property
    def dtype(self):
        """dtype of the flat parameter vector."""
        return self._template[1]

    def flatten(self, params) -> jax.Array:
        """The flat vector ``(num_params,)`` of a parameter pytree of this policy's structure."""
        treedef = self._template[0]
        if jax.tree_util.tree_structure(params) != treedef:
            raise ValueError(f"params must have the structure of init's pytree, {treedef}; "
                             f"got {jax.tree_util.tree_structure(params)}")
        return jnp.asarray(ravel_pytree(params)[0], self.dtype)

    def unflatten(self, flat) -> Any:
        """The parameter pytree of a flat vector ``(num_params,)`` (``vmap`` it for a batch)."""
        if jnp.shape(flat) != (self.num_params,):
            raise ValueError(f"flat parameters must have shape ({self.num_params},), got "
                             f"{jnp.shape(flat)}; for a batch use jax.vmap(policy.unflatten)")
        return self._template[2](jnp.asarray(flat, self.dtype))


def _action_range(size: int, low, high) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``low`` and ``high`` as tuples of ``size`` finite floats with low < high everywhere."""
    try:
        lo = np.broadcast_to(np.asarray(low, np.float64), (size,))
        hi = np.broadcast_to(np.asarray(high, np.float64), (size,))
    except (TypeError, ValueError):
        raise ValueError(f"action_low and action_high must be numbers or arrays of shape "
                         f"({size},) (action_size), got {low!r} and {high!r}") from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise ValueError(f"action_low < action_high must hold in every action dimension, "
                         f"with finite bounds; got {low!r} and {high!r}")
    return tuple(lo.tolist()), tuple(hi.tolist())


def _squash(z, low, high):
    """``tanh(z)`` scaled from [-1, 1] into [low, high] (``tanh(z)`` itself for [-1, 1]),
    clipped so that rounding cannot leave [low, high] in ``z``'s dtype."""
    lo, hi = jnp.asarray(low, z.dtype), jnp.asarray(high, z.dtype)
    return jnp.clip((hi + lo) / 2 + (hi - lo) / 2 * jnp.tanh(z), lo, hi)


def _dense_init(key, fan_in: int, fan_out: int, dtype) -> dict:
    kernel = jax.random.normal(key, (fan_in, fan_out), dtype) / np.sqrt(fan_in).astype(dtype)
    return {"kernel": kernel, "bias": jnp.zeros((fan_out,), dtype)}


def _float_dtype(dtype):
    dtype = jnp.dtype(dtype)
    if not jnp.issubdtype(dtype, jnp.floating):
        raise TypeError(f"dtype must be a floating-point dtype, got {dtype}")
    return dtype


@dataclasses.dataclass(frozen=True)
class LinearPolicy(Policy):
    """``action = squash(obs @ kernel + bias)``; params ``{"kernel": (obs, act), "bias": (act,)}``.

    ``action_low`` / ``action_high``: numbers or ``(action_size,)`` arrays, low < high;
    ``param_dtype``: the parameters' floating dtype (default float32).
    """

    obs_size: int
    action_size: int
    action_low: Any = dataclasses.field(default=-1.0, kw_only=True)
    action_high: Any = dataclasses.field(default=1.0, kw_only=True)
    param_dtype: Any = dataclasses.field(default=jnp.float32, kw_only=True)

    def __post_init__(self):
        object.__setattr__(self, "obs_size", positive_int("obs_size", self.obs_size))
        object.__setattr__(self, "action_size", positive_int("action_size", self.action_size))
        low, high = _action_range(self.action_size, self.action_low, self.action_high)
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)
        object.__setattr__(self, "param_dtype", _float_dtype(self.param_dtype))

    def init(self, key) -> dict:
        return _dense_init(key, self.obs_size, self.action_size, self.param_dtype)

    def apply(self, params, obs) -> jax.Array:
        z = jnp.asarray(obs, self.param_dtype) @ params["kernel"] + params["bias"]
        return _squash(z, self.action_low, self.action_high)


@dataclasses.dataclass(frozen=True)
class MLPPolicy(Policy):
    """A multilayer perceptron: ``activation`` after each hidden layer, ``tanh``-squashed
    and scaled output. Params: a tuple of ``{"kernel", "bias"}`` dicts, one per layer.

    ``hidden``: the hidden widths (``()`` gives a linear policy); ``activation``: any
    elementwise function (default ``jnp.tanh``); ``action_low``, ``action_high`` and
    ``param_dtype`` as for :class:`LinearPolicy`.
    """

    obs_size: int
    action_size: int
    hidden: tuple = (64, 64)
    activation: Callable = dataclasses.field(default=jnp.tanh, kw_only=True)
    action_low: Any = dataclasses.field(default=-1.0, kw_only=True)
    action_high: Any = dataclasses.field(default=1.0, kw_only=True)
    param_dtype: Any = dataclasses.field(default=jnp.float32, kw_only=True)

    def __post_init__(self):
        object.__setattr__(self, "obs_size", positive_int("obs_size", self.obs_size))
        object.__setattr__(self, "action_size", positive_int("action_size", self.action_size))
        try:
            widths = tuple(self.hidden)
        except TypeError:
            raise TypeError(f"hidden must be a sequence of layer widths, got {self.hidden!r}")
        widths = tuple(positive_int(f"hidden[{i}]", w) for i, w in enumerate(widths))
        object.__setattr__(self, "hidden", widths)
        if not callable(self.activation):
            raise TypeError(f"activation must be callable, got {self.activation!r}")
        low, high = _action_range(self.action_size, self.action_low, self.action_high)
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)
        object.__setattr__(self, "param_dtype", _float_dtype(self.param_dtype))

    def init(self, key) -> tuple:
        sizes = (self.obs_size, *self.hidden, self.action_size)
        keys = jax.random.split(key, len(sizes) - 1)
        return tuple(_dense_init(k, a, b, self.param_dtype)
                     for k, a, b in zip(keys, sizes[:-1], sizes[1:]))

    def apply(self, params, obs) -> jax.Array:
        h = jnp.asarray(obs, self.param_dtype)
        for layer in params[:-1]:
            h = self.activation(h @ layer["kernel"] + layer["bias"])
        z = h @ params[-1]["kernel"] + params[-1]["bias"]
        return _squash(z, self.action_low, self.action_high)


@dataclasses.dataclass(frozen=True, eq=False)
class FunctionPolicy(Policy):
    """Any ``apply_fn(params, obs) -> action`` with an example parameter pytree.

    ``init(key)`` returns ``example_params`` whatever the key (the example fixes the
    structure, shapes and dtypes; a strategy chooses the values). ``obs_size`` and
    ``action_size`` are optional: :class:`~.task.EnvTask` checks the action's shape by
    ``jax.eval_shape`` either way. The action is passed to the environment as ``apply_fn``
    returns it (no squashing).
    """

    apply_fn: Callable
    example_params: Any
    obs_size: int | None = dataclasses.field(default=None, kw_only=True)
    action_size: int | None = dataclasses.field(default=None, kw_only=True)

    def __post_init__(self):
        if not callable(self.apply_fn):
            raise TypeError(f"apply_fn must be callable (params, obs) -> action, got "
                            f"{type(self.apply_fn).__name__}")
        for name in ("obs_size", "action_size"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, positive_int(name, getattr(self, name)))
        leaves = jax.tree_util.tree_leaves(self.example_params)
        if not leaves:
            raise ValueError("example_params has no array leaves: nothing to search")
        for leaf in leaves:
            if not jnp.issubdtype(jnp.result_type(leaf), jnp.floating):
                raise TypeError("example_params leaves must be floating-point arrays, got "
                                f"dtype {jnp.result_type(leaf)}")

    def init(self, key) -> Any:
        del key
        return jax.tree_util.tree_map(jnp.asarray, self.example_params)

    def apply(self, params, obs) -> jax.Array:
        return self.apply_fn(params, obs)
