"""An environment and a policy as a fitness: the mean episode return of flat parameter vectors.

:class:`EnvTask` evaluates a population ``(P, num_params)`` with one ``vmap`` over
population x episodes of an episode that is one ``lax.scan`` over time
(:func:`~.rollout.episode`). Common random numbers: the key of an evaluation is split
into ``num_episodes`` reset keys, and every member of the population uses the same ones,
so the two samples of a symmetric pair start from the same states.

The protocol a loop uses: ``init_state(key) -> state``, then each update
``evaluate(params, key, state) -> (values, state)``. The state is ``()``, or with
``normalize_obs`` the :class:`~.running_stats.RunningStats` of every observation the
policies have seen so far. ``evaluate`` normalises with the state it is given (the
statistics before this update) and returns them merged with the observations of the
whole batch in this update (in ``jpgpe.optimize`` the population and the search centre,
its last row: :mod:`jpgpe.loop.fitness`).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ..validation import positive, positive_int
from . import running_stats
from .envs import EnvSpec, check_env, env_episode_length
from .rollout import episode

POLICY_METHODS = ("apply", "unflatten", "flatten", "init")


def _check_policy(policy, spec: EnvSpec) -> None:
    """Raise unless ``policy`` has the methods and sizes this env needs."""
    missing = [m for m in POLICY_METHODS if not callable(getattr(policy, m, None))]
    if missing or not isinstance(getattr(policy, "num_params", None), int):
        raise TypeError(f"policy must be a jpgpe.rl policy (init, apply, flatten, unflatten, "
                        f"num_params); {type(policy).__name__} lacks "
                        f"{missing or ['num_params']}")
    for name, size in (("obs_size", spec.obs_size), ("action_size", spec.action_size)):
        declared = getattr(policy, name, None)
        if declared is not None and declared != size:
            raise ValueError(f"policy {name}={declared} does not match the env's {name}="
                             f"{size}; build the policy with {name}={size}")
    params = jax.eval_shape(policy.init, jax.random.PRNGKey(0))
    action = jax.eval_shape(policy.apply, params,
                            jax.ShapeDtypeStruct((spec.obs_size,), spec.obs_dtype))
    if getattr(action, "shape", None) != (spec.action_size,):
        raise ValueError(f"policy.apply must map one observation ({spec.obs_size},) to one "
                         f"action ({spec.action_size},) (the env's action_size), got "
                         f"{getattr(action, 'shape', type(action).__name__)}")
    if not jnp.issubdtype(action.dtype, jnp.floating):
        raise TypeError(f"policy actions must be floating point, got dtype {action.dtype}")


class EnvTask:
    """The fitness of ``policy`` in ``env``: mean return over ``num_episodes`` episodes.

    Args:
      env: an environment with the protocol of :mod:`.envs` (checked now by
        ``jax.eval_shape``).
      policy: a :mod:`.policies` policy; its sizes must match the env's.
      episode_length: time steps per episode (an int >= 1); episodes that end earlier
        (``done``) count no reward after their end. Default: the env's own
        (``env.episode_length``, or a MuJoCo Playground env's config ``episode_length``);
        ``ValueError`` where it has none.
      num_episodes: episodes per evaluation, averaged (an int >= 1).
      center_episodes: episodes of the search centre's evaluation in ``optimize`` (its
        logged ``center_reward``): an int >= 1, default ``num_episodes``. The centre's
        episodes start from the population's reset keys, then from more of their own
        (:meth:`evaluate_with_center`).
      normalize_obs: policies see observations normalised by the running statistics
        carried in the evaluation state, clipped to ``[-obs_clip, obs_clip]``.
      obs_key: the entry of a dict observation that the policy reads.
      obs_clip: the clip of normalised observations (> 0, default 10).
      unroll: ``lax.scan``'s unroll of the time loop (speed only).

    A non-finite observation or reward before an episode's end makes that episode's
    return, and so the member's value, NaN: a loop's non-finite policy then applies
    (``optimize`` ranks it worst and counts it in ``num_nonfinite``). Non-finite
    observations are left out of the statistics.
    """

    def __init__(self, env, policy, *, episode_length=None, num_episodes=1,
                 center_episodes=None, normalize_obs=False, obs_key=None, obs_clip=10.0,
                 unroll=1):
        self.episode_length = env_episode_length(env, episode_length)
        self.num_episodes = positive_int("num_episodes", num_episodes)
        self.center_episodes = positive_int(
            "center_episodes", num_episodes if center_episodes is None else center_episodes)
        self.unroll = positive_int("unroll", unroll)
        if not isinstance(normalize_obs, bool):
            raise TypeError(f"normalize_obs must be True or False, got {normalize_obs!r}")
        self.normalize_obs = normalize_obs
        self.obs_clip = float(positive("obs_clip", obs_clip))
        self.spec = check_env(env, obs_key=obs_key,
                              action_size=getattr(policy, "action_size", None))
        _check_policy(policy, self.spec)
        self.env, self.policy = env, policy

    def __repr__(self) -> str:
        return (f"EnvTask({type(self.env).__name__}, {self.policy!r}, episode_length="
                f"{self.episode_length}, num_episodes={self.num_episodes}, center_episodes="
                f"{self.center_episodes}, normalize_obs={self.normalize_obs})")

    @property
    def num_params(self) -> int:
        """Length of the flat parameter vectors this task evaluates."""
        return self.policy.num_params

    def unflatten(self, flat):
        """The policy's parameter pytree of one flat vector ``(num_params,)``."""
        return self.policy.unflatten(flat)

    def init_params(self, key) -> jax.Array:
        """The flat vector of ``policy.init(key)`` (e.g. a strategy's initial mean)."""
        return self.policy.flatten(self.policy.init(key))

    def init_state(self, key=None):
        """The evaluation state before any update: ``()``, or with ``normalize_obs`` the
        statistics of no observations (``key`` is unused)."""
        del key
        if not self.normalize_obs:
            return ()
        return running_stats.empty(self.spec.obs_size, self.spec.obs_dtype)

    def evaluate(self, params, key, state):
        """``(values (P,), new_state)`` for a population ``params (P, num_params)``.

        ``values``: mean episode returns over ``num_episodes`` episodes whose reset keys,
        split from ``key``, are the same for every member. ``new_state``: ``state``
        merged with the observations of all members and episodes (``()`` unchanged
        without ``normalize_obs``). Jit-, vmap- and scan-able; called outside a trace, it
        runs compiled (``jax.jit``).
        """
        self._check_batch(params)
        self._check_state(state)
        return self._evaluate_jit(params, key, state)

    def evaluate_with_center(self, params, center, key, state):
        """``(values (P,), center value (), new_state)``: ``params`` as :meth:`evaluate`
        does (``P`` may be 0) and the centre ``(num_params,)`` over ``center_episodes``
        episodes, all in one batch of rollouts. The centre's reset keys are the
        population's, then (beyond ``num_episodes``) more split from ``fold_in(key, 1)``;
        ``new_state`` merges the observations of both."""
        self._check_batch(params, allow_empty=True)
        if jnp.shape(center) != (self.num_params,):
            raise ValueError(f"center must be one flat vector ({self.num_params},), got "
                             f"shape {jnp.shape(center)}")
        self._check_state(state)
        return self._with_center_jit(params, center, key, state)

    def __call__(self, params, key) -> jax.Array:
        """Values ``(P,)``, as :meth:`evaluate` from :meth:`init_state` (so no normalisation:
        observations pass unchanged): a fitness ``(params, key) -> values``."""
        return self.evaluate(params, key, self.init_state())[0]

    def evaluate_policy(self, params, key, num_episodes=None, state=None) -> jax.Array:
        """Mean return () of one flat vector ``(num_params,)`` over ``num_episodes``
        (default this task's) episodes with reset keys split from ``key``.

        ``state``: the statistics to normalise with, required when ``normalize_obs`` (one
        run's final evaluation state; :meth:`evaluate_result` scores every run with its own).
        """
        num_episodes = positive_int("num_episodes", self.num_episodes if num_episodes is None
                                    else num_episodes)
        if jnp.shape(params) != (self.num_params,):
            raise ValueError(f"params must be one flat vector ({self.num_params},), got "
                             f"shape {jnp.shape(params)}")
        if state is None and self.normalize_obs:
            raise ValueError("this task normalises observations: pass state= (the run's "
                             "statistics, e.g. one run of result.final_fitness_state), or "
                             "score a whole result with task.evaluate_result(result, key)")
        state = self.init_state() if state is None else state
        self._check_state(state)
        return self._policy_jit(params, key, state, num_episodes)

    def evaluate_result(self, result, key, num_episodes=None) -> jax.Array:
        """Mean return ``(R,)`` of every run's final centre (``result.center_params``) over
        ``num_episodes`` episodes of reset keys split from ``key`` (the same for every run),
        each normalised with its own run's statistics (``result.final_fitness_state``)."""
        num_episodes = positive_int("num_episodes", self.num_episodes if num_episodes is None
                                    else num_episodes)
        centers = jnp.asarray(result.center_params)
        if centers.ndim != 2 or centers.shape[1] != self.num_params:
            raise ValueError(f"result.center_params must be (runs, {self.num_params}), got "
                             f"shape {centers.shape}: a result of this task?")
        states = result.final_fitness_state
        if not self.normalize_obs:
            return jax.vmap(lambda c: self._policy_jit(c, key, (), num_episodes))(centers)
        self._check_state(jax.tree.map(lambda x: x[0], states))
        return jax.vmap(lambda c, st: self._policy_jit(c, key, st, num_episodes))(centers, states)

    # ---- implementation --------------------------------------------------------------------
    def _check_batch(self, params, allow_empty: bool = False) -> None:
        shape = jnp.shape(params)
        if len(shape) != 2 or shape[1] != self.num_params or shape[0] < (not allow_empty):
            raise ValueError(f"params must be a population (P, {self.num_params}) with P >= "
                             f"1 (num_params={self.num_params}), got shape {shape}")

    def _check_state(self, state) -> None:
        like = jax.eval_shape(self.init_state)
        got = jax.tree_util.tree_map(jnp.shape, state)
        if jax.tree_util.tree_structure(state) != jax.tree_util.tree_structure(like) or \
                got != jax.tree_util.tree_map(lambda s: s.shape, like):
            raise ValueError(f"state must be what init_state() returns (normalize_obs="
                             f"{self.normalize_obs}): {like}; got {state!r}")

    def _rollouts(self, rows, keys, stats):
        """Returns ``(M,)`` and accumulators ``(M, ...)`` (or ``()``) of one episode per row
        ``rows[i]`` from reset key ``keys[i]``: one ``vmap``."""
        def one(flat, episode_key):
            policy_params = self.policy.unflatten(flat)

            def act(obs):
                if self.normalize_obs:
                    obs = running_stats.normalize(stats, obs, self.obs_clip)
                return self.policy.apply(policy_params, obs)

            return episode(self.env, act, episode_key, self.episode_length,
                           obs_key=self.spec.obs_key, track_obs=self.normalize_obs,
                           unroll=self.unroll)

        return jax.vmap(one)(rows, keys)

    def _returns(self, params, key, stats, num_episodes: int, center=None):
        """Returns ``(P, E)`` (and with ``center`` its ``(center_episodes,)``) and the
        accumulators of all episodes, member by member, the centre's last."""
        keys = jax.random.split(key, num_episodes)
        num_members = params.shape[0]
        rows = jnp.repeat(params, num_episodes, axis=0)
        row_keys = jnp.tile(keys, (num_members,) + (1,) * (keys.ndim - 1))
        if center is not None:
            rows = jnp.concatenate([rows, jnp.broadcast_to(center, (self.center_episodes,
                                                                    center.shape[0]))])
            row_keys = jnp.concatenate([row_keys, self._center_keys(key, keys)])
        returns, acc = self._rollouts(rows, row_keys, stats)
        split = num_members * num_episodes
        members = returns[:split].reshape(num_members, num_episodes)
        return (members, acc) if center is None else (members, returns[split:], acc)

    def _center_keys(self, key, keys):
        """The centre's ``center_episodes`` reset keys: the population's, then more."""
        extra = self.center_episodes - keys.shape[0]
        if extra <= 0:
            return keys[:self.center_episodes]
        return jnp.concatenate([keys, jax.random.split(jax.random.fold_in(key, 1), extra)])

    def _merged(self, state, acc):
        return running_stats.merge(state, running_stats.combine(acc)) if self.normalize_obs \
            else state

    def _evaluate(self, params, key, state):
        returns, acc = self._returns(params, key, state, self.num_episodes)
        return returns.mean(axis=1), self._merged(state, acc)

    def _evaluate_with_center(self, params, center, key, state):
        returns, center_returns, acc = self._returns(params, key, state, self.num_episodes,
                                                     center)
        return returns.mean(axis=1), center_returns.mean(), self._merged(state, acc)

    @functools.cached_property
    def _with_center_jit(self):
        return jax.jit(self._evaluate_with_center)

    @functools.cached_property
    def _evaluate_jit(self):
        return jax.jit(self._evaluate)

    @functools.cached_property
    def _policy_jit(self):
        def mean_return(params, key, state, num_episodes):
            return self._returns(params[None], key, state, num_episodes)[0][0].mean()

        return jax.jit(mean_return, static_argnums=3)
