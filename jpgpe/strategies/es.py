"""The (μ,λ)-ES with self-adaptive per-parameter mutation strengths (Schwefel, 1995).

The paper compares against this evolution strategy (Sec. III-A). Each of λ offspring
takes a parent chosen uniformly from the μ parents, mutates its step sizes log-normally,

    s'_i = s_i · exp(τ' N(0, 1) + τ N_i(0, 1)),

and then its object variables, x'_i = x_i + s'_i N_i(0, 1). The μ best offspring become
the next parents (comma selection: parents never survive). Rewards are maximised.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import validation
from ..strategy import Strategy, register

Array = jax.Array


class ESHyperparams(NamedTuple):
    """Numeric hyperparameters of :class:`ES`.

    Attributes:
      init_step: initial mutation strength of every parameter (> 0).
      tau_global: τ', the learning rate of the shared log-normal factor (>= 0).
      tau_local: τ, the learning rate of the per-parameter factors (>= 0).
      min_step, max_step: bounds of the mutation strengths (0 < min_step < max_step); the
        upper bound keeps a log-normal random walk of the strengths (as under pure noise)
        finite.
    """

    init_step: Any
    tau_global: Any
    tau_local: Any
    min_step: Any
    max_step: Any


class ESState(NamedTuple):
    """Parents ``(μ, n)``, their step sizes ``(μ, n)`` and rewards ``(μ,)`` (sorted, best first)."""

    parents: Array
    steps: Array
    parent_rewards: Array
    num_updates: Array
    hyperparams: ESHyperparams


class ESAsk(NamedTuple):
    offspring: Array
    steps: Array


@register(label="ES", slug="es", examples={"": dict(num_parents=3, num_offspring=8)})
@dataclasses.dataclass(frozen=True, repr=False)
class ES(Strategy):
    """(μ,λ)-ES with self-adaptive step sizes, the paper's evolutionary baseline.

    Args:
      num_params: n.
      init_interval: ``(low, high)``: the first parents are uniform in it.
      num_parents: μ (static).
      num_offspring: λ > μ (static); the population of every ``ask`` is ``(λ, n)``.
      init_step: initial step size (None: the interval's width/√12).
      tau_global, tau_local: None for Schwefel's defaults 1/√(2n) and 1/√(2√n).
      min_step, max_step: bounds of the step sizes (None for max_step: 10× the interval's
        width).
      recombination: ``"none"`` (each offspring mutates one parent) or ``"intermediate"``
        (each offspring starts from the mean of all parents, steps from their geometric mean).
    """

    Hyperparams: ClassVar[type] = ESHyperparams

    num_params: int
    init_interval: tuple[float, float] = (-1.0, 1.0)
    _: dataclasses.KW_ONLY
    num_parents: int = 15
    num_offspring: int = 100
    init_step: float | None = None
    tau_global: float | None = None
    tau_local: float | None = None
    min_step: float = 1e-10
    max_step: float | None = None
    recombination: str = "none"

    def __post_init__(self):
        self._check_base_fields()
        self._set("num_parents", validation.positive_int("num_parents", self.num_parents))
        self._set("num_offspring", validation.positive_int("num_offspring", self.num_offspring))
        if self.num_offspring <= self.num_parents:
            raise ValueError(
                f"a (mu,lambda)-ES needs num_offspring > num_parents, got "
                f"({self.num_parents},{self.num_offspring})"
            )
        validation.one_of("recombination", self.recombination, {"none", "intermediate"})
        for name in ("init_step", "tau_global", "tau_local", "min_step", "max_step"):
            value = getattr(self, name)
            if value is not None:
                self._set(name, validation.scalar(name, value))
        self.check_hyperparams(self.default_hyperparams())

    @property
    def population_size(self) -> int:
        return self.num_offspring

    def default_hyperparams(self) -> ESHyperparams:
        low, high = self.init_interval
        n = self.num_params
        given = lambda value, default: default if value is None else value  # noqa: E731
        return ESHyperparams(
            init_step=given(self.init_step, (high - low) / math.sqrt(12.0)),
            tau_global=given(self.tau_global, 1.0 / math.sqrt(2.0 * n)),
            tau_local=given(self.tau_local, 1.0 / math.sqrt(2.0 * math.sqrt(n))),
            min_step=self.min_step,
            max_step=given(self.max_step, 10.0 * (high - low)),
        )

    def _check_hyperparam_values(self, hp):
        validation.positive("init_step", hp.init_step)
        validation.non_negative("tau_global", hp.tau_global)
        validation.non_negative("tau_local", hp.tau_local)
        validation.positive("min_step", hp.min_step)
        validation.positive("max_step", hp.max_step)
        if np.any(np.asarray(hp.min_step) >= np.asarray(hp.max_step)):
            raise ValueError(f"min_step must be < max_step, got {hp.min_step!r} >= {hp.max_step!r}")

    def init(self, key: Array, hyperparams: ESHyperparams | None = None, mean=None) -> ESState:
        """First parents uniform in ``init_interval`` (or all at ``mean``)."""
        hp = self._hyperparams_or_default(hyperparams)
        dtype = hp.init_step.dtype
        low, high = self.init_interval
        shape = (self.num_parents, self.num_params)
        parents = jax.random.uniform(key, shape, dtype, low, high)
        if mean is not None:
            parents = jnp.broadcast_to(self._check_vector("mean", mean).astype(dtype), shape)
        return ESState(
            parents=parents,
            steps=jnp.full(shape, hp.init_step, dtype),
            parent_rewards=jnp.full((self.num_parents,), -jnp.inf, dtype),
            num_updates=jnp.zeros((), jnp.int32),
            hyperparams=hp,
        )

    def ask(self, key: Array, state: ESState):
        """λ mutated offspring, ``(num_offspring, num_params)``."""
        if state.parents.shape != (self.num_parents, self.num_params):
            raise ValueError(
                f"state's parents have shape {state.parents.shape}, this strategy expects "
                f"({self.num_parents}, {self.num_params})"
            )
        hp = state.hyperparams
        key_p, key_g, key_l, key_x = jax.random.split(key, 4)
        lam, n = self.num_offspring, self.num_params
        dtype = state.parents.dtype
        if self.recombination == "intermediate":
            base_x = jnp.broadcast_to(state.parents.mean(0), (lam, n))
            base_s = jnp.broadcast_to(jnp.exp(jnp.log(state.steps).mean(0)), (lam, n))
        else:
            idx = jax.random.randint(key_p, (lam,), 0, self.num_parents)
            base_x, base_s = state.parents[idx], state.steps[idx]
        shared = jax.random.normal(key_g, (lam, 1), dtype)
        local = jax.random.normal(key_l, (lam, n), dtype)
        steps = base_s * jnp.exp(hp.tau_global * shared + hp.tau_local * local)
        steps = jnp.clip(steps, hp.min_step, hp.max_step)
        offspring = base_x + steps * jax.random.normal(key_x, (lam, n), dtype)
        return offspring, ESAsk(offspring, steps)

    def _tell(self, state: ESState, ask_state: ESAsk, rewards: Array) -> ESState:
        best_rewards, best = jax.lax.top_k(rewards, self.num_parents)  # comma selection
        return ESState(
            parents=ask_state.offspring[best],
            steps=ask_state.steps[best],
            parent_rewards=best_rewards,
            num_updates=state.num_updates + 1,
            hyperparams=state.hyperparams,
        )

    def center(self, state: ESState) -> Array:
        """The best parent of the last generation, ``(num_params,)``; for a batch of states
        (leading axes, e.g. ``OptimizeResult.final_state``) one per state."""
        return state.parents[..., 0, :]
