"""Environments: the MJX / Brax / MuJoCo Playground protocol, its eager check, Playground.

An environment is any object with two pure functions of one environment (no batch axis;
:class:`~.task.EnvTask` vmaps them):

* ``reset(key) -> state`` with a PRNG key (raw ``uint32[2]``, as ``jax.random.PRNGKey``);
* ``step(state, action) -> state`` with ``action`` of shape ``(action_size,)``;

where ``state`` is a pytree with attributes ``obs`` (a float vector ``(obs_size,)``, or a
dict of them from which ``obs_key`` picks one), ``reward`` and ``done`` (scalars; an
episode ends at the first step whose ``done`` is nonzero). ``step`` must return a state
with the structure, shapes and dtypes of ``reset``'s: ``lax.scan`` carries it.
``env.action_size`` (an int) gives the action size where the environment has it.
"""
from __future__ import annotations

import contextlib
import difflib
import importlib.util
import logging
import numbers
from collections.abc import Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .. import imports
from ..validation import positive_int

PROTOCOL_FIELDS = ("obs", "reward", "done")
_LOG = logging.getLogger("jpgpe.rl")
INSTALL_HINT = 'pip install "jpgpe[rl]" (MuJoCo Playground, package playground, Python >= 3.11)'


class EnvSpec(NamedTuple):
    """What :func:`check_env` found out about an environment."""

    obs_size: int
    action_size: int
    obs_dtype: Any
    obs_key: str | None


def observation(state, obs_key: str | None = None) -> jax.Array:
    """``state.obs``, or its entry ``obs_key`` when the observation is a dict."""
    obs = state.obs
    if isinstance(obs, Mapping):
        if obs_key is None:
            raise TypeError(f"the env's observations are a dict with keys {sorted(obs)}; "
                            "choose the policy's input with obs_key=<one of them>")
        if obs_key not in obs:
            raise ValueError(f"obs_key={obs_key!r} is not a key of the env's observation "
                             f"dict; allowed: {sorted(obs)}")
        return obs[obs_key]
    if obs_key is not None:
        raise ValueError(f"obs_key={obs_key!r} was given but the env's observation is an "
                         "array, not a dict; leave obs_key=None")
    return obs


def _protocol_view(state, what: str):
    """``(obs, reward, done)`` of ``state``, or a TypeError naming the missing fields."""
    missing = [name for name in PROTOCOL_FIELDS if not hasattr(state, name)]
    if missing:
        raise TypeError(f"{what} must return a state with fields {list(PROTOCOL_FIELDS)} "
                        f"(the MJX / Brax / Playground protocol); {type(state).__name__} "
                        f"has no {missing}")
    return state.obs, state.reward, state.done


def _describe(spec) -> str:
    return f"{jnp.dtype(spec.dtype)}{tuple(spec.shape)}"


def _check_fields(obs, reward, done, what: str) -> None:
    if not isinstance(obs, jax.ShapeDtypeStruct):
        raise TypeError(f"{what}: obs must be an array, got {type(obs).__name__}")
    if obs.ndim != 1:
        raise ValueError(f"{what}: obs must be a vector (obs_size,), got shape {obs.shape}")
    if not jnp.issubdtype(obs.dtype, jnp.floating):
        raise TypeError(f"{what}: obs must be floating point, got dtype {obs.dtype}")
    for name, value in (("reward", reward), ("done", done)):
        if not isinstance(value, jax.ShapeDtypeStruct) or value.shape != ():
            shape = getattr(value, "shape", type(value).__name__)
            raise ValueError(f"{what}: {name} must be a scalar (one environment, shape ()), "
                             f"got {shape}")
    if not (jnp.issubdtype(reward.dtype, jnp.floating)
            or jnp.issubdtype(reward.dtype, jnp.integer)):
        raise TypeError(f"{what}: reward must be a real number, got dtype {reward.dtype}")


def _carry_mismatch(before, after) -> str | None:
    """How ``after`` differs from ``before`` as a scan carry (structure, shapes, dtypes)."""
    if jax.tree_util.tree_structure(before) != jax.tree_util.tree_structure(after):
        return (f"its structure {jax.tree_util.tree_structure(after)} differs from reset's "
                f"{jax.tree_util.tree_structure(before)}")
    paths = jax.tree_util.tree_flatten_with_path(before)[0]
    for (path, a), b in zip(paths, jax.tree_util.tree_leaves(after)):
        if (a.shape, jnp.dtype(a.dtype)) != (b.shape, jnp.dtype(b.dtype)):
            return (f"state{jax.tree_util.keystr(path)} is {_describe(a)} after reset but "
                    f"{_describe(b)} after step")
    return None


def env_action_size(env, fallback: int | None = None) -> int:
    """``env.action_size`` if the env has one, else ``fallback`` (e.g. the policy's)."""
    size = getattr(env, "action_size", None)
    if size is None:
        size = fallback
    if size is None:
        raise TypeError(f"{type(env).__name__} has no action_size and none was given; "
                        "give the policy an action_size")
    if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 1:
        raise TypeError(f"the env's action_size must be an integer >= 1, got {size!r}")
    return int(size)


def env_episode_length(env, given: int | None = None) -> int:
    """``given``, else the env's own episode length: ``env.episode_length`` (Brax's
    ``EpisodeWrapper``) or ``env._config.episode_length`` (a MuJoCo Playground env)."""
    if given is not None:
        return positive_int("episode_length", given)
    for where, owner in (("env.episode_length", env),
                         ("env._config.episode_length", getattr(env, "_config", None))):
        length = getattr(owner, "episode_length", None)
        if length is not None:
            return positive_int(where, length)
    raise ValueError(f"{type(env).__name__} has no episode length of its own (no "
                     "env.episode_length, no Playground config's episode_length): pass "
                     "episode_length=<time steps per episode>")


def check_env(env, *, obs_key: str | None = None, action_size: int | None = None) -> EnvSpec:
    """Check ``env`` against the protocol by ``jax.eval_shape`` (nothing runs), or raise.

    ``action_size`` is used where the env has no ``action_size`` of its own. Raises
    ``TypeError`` / ``ValueError`` naming the method and field at fault: missing
    ``reset``/``step`` or fields, a non-vector or non-float ``obs``, a dict ``obs``
    without ``obs_key``, non-scalar ``reward``/``done``, or a ``step`` whose state
    differs from ``reset``'s in structure, shape or dtype.
    """
    for name in ("reset", "step"):
        if not callable(getattr(env, name, None)):
            raise TypeError(f"env must have a {name} method (reset(key) -> state, "
                            f"step(state, action) -> state); {type(env).__name__} has none")
    key = jax.random.PRNGKey(0)
    obs, reward, done = jax.eval_shape(
        lambda k: _protocol_view(env.reset(k), "env.reset(key)"), key)
    obs = observation(_Obs(obs), obs_key)
    _check_fields(obs, reward, done, "env.reset(key)")
    size = env_action_size(env, action_size)

    def reset_and_step(k):
        state = env.reset(k)
        after = env.step(state, jnp.zeros((size,), obs.dtype))
        view = _protocol_view(after, "env.step(state, action)")
        return state, after, (observation(_Obs(view[0]), obs_key), *view[1:])

    before, after, view = jax.eval_shape(reset_and_step, key)
    _check_fields(*view, "env.step(state, action)")
    mismatch = _carry_mismatch(before, after)
    if mismatch:
        raise ValueError("env.step(state, action) must return a state like env.reset(key)'s "
                         f"(lax.scan carries it), but {mismatch}")
    return EnvSpec(int(obs.shape[0]), size, jnp.dtype(obs.dtype), obs_key)


class _Obs(NamedTuple):
    obs: Any


#: the MJX implementations ``from_playground`` takes: MJX in JAX, or NVIDIA Warp (CUDA only)
PLAYGROUND_IMPLS = ("jax", "warp")


def _has_warp() -> bool:
    """Whether NVIDIA Warp (package ``warp-lang``) can be imported."""
    return importlib.util.find_spec("warp") is not None


def from_playground(name: str, impl: str | None = None, **config_overrides):
    """The MuJoCo Playground environment ``name`` (``registry.load``) with these overrides.

    ``impl``: the MJX implementation, ``"jax"`` (the default on every machine: MJX in JAX,
    what jpgpe's batched rollouts are built for) or ``"warp"`` (Playground's own default
    on a CUDA GPU; needs ``warp-lang``, else ``ImportError`` saying so). Environments
    without an ``impl`` setting ignore it. The backend that runs is logged (logger
    ``jpgpe.rl``) and is ``env.mjx_model.impl``. Needs the ``rl`` extra; raises
    ``ImportError`` saying how to install it, ``ValueError`` for an unknown impl or name
    (with the closest names). MJX's notice that Warp failed to import is dropped (logged
    at debug level) unless ``impl="warp"``.
    """
    impl = "jax" if impl is None else impl
    if impl not in PLAYGROUND_IMPLS:
        raise ValueError(f"impl must be one of {PLAYGROUND_IMPLS} (or None: 'jax'), got {impl!r}")
    try:
        with contextlib.nullcontext() if impl == "warp" else imports.without_warp_notice():
            from mujoco_playground import registry
    except ImportError as err:
        raise ImportError(f"jpgpe.rl.from_playground needs MuJoCo Playground: {INSTALL_HINT}"
                          ) from err
    if name not in registry.ALL_ENVS:
        raise ValueError(f"unknown Playground environment {name!r}; "
                         f"{_did_you_mean(name, registry.ALL_ENVS)}allowed: "
                         f"{sorted(registry.ALL_ENVS)}")
    if impl == "warp" and not _has_warp():
        raise ImportError("impl='warp' needs NVIDIA Warp on a CUDA GPU: pip install warp-lang "
                          "(or impl='jax', MJX in JAX, which needs nothing more)")
    overrides = dict(config_overrides)
    if "impl" in registry.get_default_config(name):
        overrides["impl"] = impl
        _LOG.info("from_playground(%r): MJX implementation %r", name, impl)
    return registry.load(name, config_overrides=overrides or None)


def _did_you_mean(name: str, names) -> str:
    """``"did you mean 'X'? "`` for the names closest to ``name`` (case aside), or ``""``."""
    by_lower = {n.lower(): n for n in names}
    close = ([name.lower()] if name.lower() in by_lower
             else difflib.get_close_matches(name.lower(), by_lower, n=3))
    if not close:
        return ""
    quoted = [repr(by_lower[c]) for c in close]
    either = quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"
    return f"did you mean {either}? "


#: what MuJoCo's ``mujoco.mjx.warp`` prints where NVIDIA Warp is missing or broken
