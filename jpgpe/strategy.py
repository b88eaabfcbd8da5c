"""The contract every jpgpe strategy meets, and the checks they share.

A strategy is a small immutable object holding only *static* configuration (sizes, flags,
the optax transformation). Its numeric hyperparameters live in a NamedTuple that the state
carries, so ``jax.vmap`` over states (or over hyperparameters passed to ``init``) sweeps
meta-parameters without retracing. The three verbs are pure and jit-able::

    state = strategy.init(key, hyperparams=None)          # hyperparams: NamedTuple or None
    population, ask_state = strategy.ask(key, state)      # (population_size, num_params)
    state = strategy.tell(state, ask_state, rewards)      # rewards (population_size,), maximised

Rewards are maximised. The non-finite policy of :mod:`jpgpe.normalization` applies in
``tell``.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from . import normalization, validation
from .kernels import tree_select

Array = jax.Array


class Strategy:
    """Base class: shared validation and the non-finite reward policy."""

    #: name of the hyperparameter NamedTuple class (set by subclasses)
    Hyperparams: type = NamedTuple

    num_params: int
    population_size: int

    def __init__(self, num_params: int, init_interval, dtype=None):
        self.num_params = validation.positive_int("num_params", num_params)
        self.init_interval = validation.interval("init_interval", init_interval)
        self.dtype = dtype

    # -- hyperparameters --------------------------------------------------------------
    def default_hyperparams(self):
        """The numeric hyperparameters given to the constructor, as a NamedTuple of floats."""
        return self._default_hyperparams

    def check_hyperparams(self, hyperparams) -> None:
        """Raise if ``hyperparams`` is not this strategy's NamedTuple of valid values.

        Leaves may be scalars or arrays (a batch of settings). Runs eagerly on concrete
        values; traced values are skipped.
        """
        if not isinstance(hyperparams, self.Hyperparams):
            raise TypeError(
                f"hyperparams must be a {self.Hyperparams.__name__} "
                f"(from {type(self).__name__}.default_hyperparams()), got {type(hyperparams).__name__}"
            )
        if any(isinstance(v, jax.core.Tracer) for v in hyperparams):
            return
        self._check_hyperparam_values(hyperparams)

    def _check_hyperparam_values(self, hp) -> None:  # pragma: no cover - overridden
        pass

    def _hyperparams_or_default(self, hyperparams):
        if hyperparams is None:
            hyperparams = self._default_hyperparams
        self.check_hyperparams(hyperparams)
        dtype = self.dtype or jnp.result_type(float)
        return jax.tree.map(lambda v: jnp.asarray(v, dtype), hyperparams)

    # -- shared checks ----------------------------------------------------------------
    def _check_rewards(self, rewards) -> Array:
        rewards = jnp.asarray(rewards)
        if rewards.shape != (self.population_size,):
            raise ValueError(
                f"{type(self).__name__}.tell expects rewards of shape ({self.population_size},) "
                f"(one per member of the population), got {rewards.shape}"
            )
        if not jnp.issubdtype(rewards.dtype, jnp.floating):
            rewards = rewards.astype(jnp.result_type(float))
        return rewards

    def _check_vector(self, name: str, x) -> Array:
        x = jnp.asarray(x)
        if x.shape != (self.num_params,):
            raise ValueError(
                f"{name} must have shape ({self.num_params},) (num_params), got {x.shape}"
            )
        return x

    def tell(self, state, ask_state, rewards):
        """Update ``state`` from the rewards (maximised) of the population from ``ask``.

        Args:
          state: the strategy state the population was asked from.
          ask_state: the second output of :meth:`ask`.
          rewards: ``(population_size,)`` rewards. A NaN or ±inf reward is treated as the
            lowest finite reward of the batch; if none is finite the state is returned
            unchanged.

        Returns:
          The new state.
        """
        rewards, any_finite = normalization.replace_nonfinite(self._check_rewards(rewards))
        return self._guarded_tell(state, ask_state, rewards, any_finite)

    def _guarded_tell(self, state, ask_state, rewards, any_finite):
        """The new state, or ``state`` itself where ``any_finite`` is false.

        The default selects between whole states; a strategy that changes only a few
        entries per update may override it to guard just those.
        """
        return tree_select(any_finite, self._tell(state, ask_state, rewards), state)

    def _tell(self, state, ask_state, rewards):  # pragma: no cover - overridden
        raise NotImplementedError

    # -- layout of a population, for sharding ----------------------------------------
    def sample_axes(self) -> dict[str, int]:
        """The axes that index samples, by name and size: ``{"population": P, ...}``.

        ``optimize(shard="pairs")`` splits arrays along these axes over the devices.
        """
        return {"population": self.population_size}

    def ask_state_axes(self, ask_state):
        """For each leaf of ``ask_state``, the :meth:`sample_axes` name that its leading axis
        indexes (None: not indexed by sample). Default: every leaf by ``"population"``."""
        return jax.tree.map(lambda _: "population", ask_state)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self._describe().items())
        return f"{type(self).__name__}({fields})"

    def _describe(self) -> dict[str, Any]:
        return {"num_params": self.num_params, "init_interval": self.init_interval}
