"""Episodes of any environment driven by any policy, as ``lax.scan`` over ``env.step``.

Nothing here is specific to the pendulum: ``env`` is anything with the MJX / Brax /
Playground protocol (``reset(key) -> state``, ``step(state, action) -> state``, ``state``
a pytree with ``obs``, ``reward`` and ``done``) and ``policy`` any ``(params, obs) ->
action``. The return is the sum of the rewards up to and including the first step whose
``done`` is nonzero; later steps still run (fixed-length scans vectorise) but count nothing.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def episode(env, policy, params, num_steps: int, *, unroll: int = 1, key=None,
            record: bool = False):
    """One episode of ``num_steps`` steps: ``(return, steps)``.

    ``steps`` is ``None`` unless ``record``; then it is a tuple ``(action, obs, reward,
    done)`` of arrays with a leading time axis: the action applied in each step and the
    observation, reward and done after it. ``unroll`` is
    ``lax.scan``'s: time steps per loop iteration, the same results for every value.
    ``key`` (default ``PRNGKey(0)``) goes to ``env.reset``.
    """
    state = env.reset(jax.random.PRNGKey(0) if key is None else key)

    def body(carry, _):
        state, ret, alive = carry
        action = policy(params, state.obs)
        state = env.step(state, action)
        ret = ret + jnp.where(alive, state.reward, 0)
        alive = alive & (state.done == 0)
        out = (action, state.obs, state.reward, state.done) if record else None
        return (state, ret, alive), out

    carry = (state, jnp.zeros_like(state.reward), jnp.asarray(True))
    (_, ret, _), steps = jax.lax.scan(body, carry, None, length=int(num_steps), unroll=unroll)
    return ret, steps


def rollout_returns(env, policy, params_batch, num_steps: int, *, unroll: int = 1, key=None):
    """Episode returns ``(P,)`` for a batch of parameter pytrees with leading axis ``P``.

    Episode ``i`` resets with ``jax.random.split(key, P)[i]`` (``key`` default
    ``PRNGKey(0)``).
    """
    return _batched(env, policy, params_batch, num_steps, unroll, key, record=False)[0]


def rollout_steps(env, policy, params_batch, num_steps: int, *, unroll: int = 1, key=None):
    """``(returns, steps)`` of :func:`episode` with ``record=True`` for a batch, ``(P, T, ...)``.

    The same episodes (and keys) as :func:`rollout_returns`.
    """
    return _batched(env, policy, params_batch, num_steps, unroll, key, record=True)


def _batched(env, policy, params_batch, num_steps, unroll, key, record):
    batch = jax.tree_util.tree_leaves(params_batch)[0].shape[0]
    keys = jax.random.split(jax.random.PRNGKey(0) if key is None else key, batch)

    def one(params, k):
        return episode(env, policy, params, num_steps, unroll=unroll, key=k, record=record)

    return jax.vmap(one)(params_batch, keys)
