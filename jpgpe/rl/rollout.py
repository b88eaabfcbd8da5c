"""One episode of an environment under an action function: a ``lax.scan`` over time.

The return sums the rewards up to and including the first step whose ``done`` is nonzero;
later steps still run (a fixed-length scan vectorises) but count nothing. An episode whose
reset observation, or any reward or observation of a step taken before it ended, is not
finite returns NaN. With ``track_obs`` the episode also accumulates the statistics of the
finite observations the action function saw before the end (:mod:`.running_stats`).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from . import running_stats
from .envs import observation


def _finite(x) -> jax.Array:
    return jnp.all(jnp.isfinite(x))


def episode(env, act, key, num_steps: int, *, obs_key=None, track_obs: bool = False,
            unroll: int = 1):
    """``(return, accumulator)`` of one episode from ``env.reset(key)``.

    ``act(obs) -> action`` chooses the actions. ``accumulator`` is a
    :class:`~.running_stats.Accumulator` with ``track_obs``, else ``()``.
    """
    state = env.reset(key)
    obs = observation(state, obs_key)
    ret = jnp.zeros((), jnp.result_type(state.reward, jnp.float32))
    acc = running_stats.start(obs.shape[-1], obs.dtype) if track_obs else ()

    def body(carry, _):
        state, ret, alive, bad, acc = carry
        obs = observation(state, obs_key)
        if track_obs:
            acc = running_stats.accumulate(acc, obs, alive & _finite(obs))
        state = env.step(state, act(obs))
        ret = ret + jnp.where(alive, state.reward, 0)
        ok = jnp.isfinite(state.reward) & _finite(observation(state, obs_key))
        bad = bad | (alive & ~ok)
        alive = alive & (state.done == 0)
        return (state, ret, alive, bad, acc), None

    carry = (state, ret, jnp.asarray(True), ~_finite(obs), acc)
    (_, ret, _, bad, acc), _ = jax.lax.scan(body, carry, None, length=num_steps,
                                            unroll=unroll)
    return jnp.where(bad, jnp.nan, ret), acc
