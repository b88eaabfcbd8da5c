"""The protocol every jpgpe strategy meets, the registry of strategies, and shared checks.

A strategy is a frozen, hashable dataclass holding only *static* configuration: equal
strategies compare and hash equal, so they share compiled programs, and a checkpoint's
fingerprint is built from the fields (:meth:`Strategy.fingerprint`). Its numeric
hyperparameters live in a NamedTuple that the state carries, so ``jax.vmap`` over states
(or over hyperparameters passed to ``init``) sweeps meta-parameters without retracing.
The verbs are pure and jit-able::

    state = strategy.init(key, hyperparams=None)          # hyperparams: NamedTuple or None
    population, ask_state = strategy.ask(key, state)      # (population_size, num_params)
    state = strategy.tell(state, ask_state, rewards)      # rewards (population_size,), maximised
    theta = strategy.center(state)                        # (num_params,): the search centre

Rewards are maximised. The non-finite policy of :mod:`jpgpe.normalization` applies in
``tell``. A strategy class joins the library with :func:`register`.
"""
from __future__ import annotations

import abc
import dataclasses
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, NamedTuple

import jax
import jax.numpy as jnp

from . import normalization, validation
from .updates import tree_select

Array = jax.Array


class Strategy(abc.ABC):
    """The protocol: ``init``, ``ask``, ``tell``, ``center``, ``population_size``,
    ``default_hyperparams``; plus shared validation and the non-finite reward policy.

    Subclasses are frozen dataclasses declaring ``num_params`` and ``init_interval`` and
    implement ``_tell`` (or ``_guarded_tell``) rather than ``tell``.
    """

    #: the hyperparameter NamedTuple class of the strategy
    Hyperparams: ClassVar[type] = NamedTuple

    num_params: int
    init_interval: tuple[float, float]

    def _check_base_fields(self) -> None:
        """Validate and normalise ``num_params`` and ``init_interval`` (in ``__post_init__``)."""
        self._set("num_params", validation.positive_int("num_params", self.num_params))
        self._set("init_interval", validation.interval("init_interval", self.init_interval))

    def _set(self, name: str, value) -> None:
        """Store a normalised field value on the frozen instance (``__post_init__`` only)."""
        object.__setattr__(self, name, value)

    # -- the protocol ---------------------------------------------------------------------
    @property
    @abc.abstractmethod
    def population_size(self) -> int:
        """Evaluations per update: the rows of every ``ask``."""

    @abc.abstractmethod
    def default_hyperparams(self):
        """The numeric hyperparameters given to the constructor, as a NamedTuple of floats."""

    @abc.abstractmethod
    def init(self, key: Array, hyperparams=None, mean=None):
        """A fresh state (``mean``: an optional ``(num_params,)`` starting point)."""

    @abc.abstractmethod
    def ask(self, key: Array, state):
        """``(population, ask_state)``: ``(population_size, num_params)`` samples."""

    @abc.abstractmethod
    def center(self, state) -> Array:
        """The search centre ``(num_params,)``; for a batch of states one per state."""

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
        return self._guarded_tell(state, ask_state,
                                  normalization.clean_batch(self._check_rewards(rewards)))

    def _guarded_tell(self, state, ask_state, batch: normalization.Batch):
        """The new state from the cleaned ``batch``, or ``state`` itself where none of its
        rewards was finite."""
        return tree_select(batch.any_finite, self._tell(state, ask_state, batch.rewards), state)

    def _tell(self, state, ask_state, rewards):  # pragma: no cover - overridden
        raise NotImplementedError

    # -- hyperparameters ------------------------------------------------------------------
    @property
    def dtype(self):
        """The float dtype of states: JAX's default (float64 under ``jax_enable_x64``)."""
        return jnp.result_type(float)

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
            hyperparams = self.default_hyperparams()
        self.check_hyperparams(hyperparams)
        return jax.tree.map(lambda v: jnp.asarray(v, self.dtype), hyperparams)

    # -- shared checks --------------------------------------------------------------------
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

    # -- layout of a population, for sharding ---------------------------------------------
    def sample_axes(self) -> dict[str, int]:
        """The axes that index samples, by name and size: ``{"population": P, ...}``.

        ``optimize(shard="pairs")`` splits arrays along these axes over the devices.
        """
        return {"population": self.population_size}

    def ask_state_axes(self, ask_state):
        """For each leaf of ``ask_state``, the :meth:`sample_axes` name that its leading axis
        indexes (None: not indexed by sample). Default: every leaf by ``"population"``."""
        return jax.tree.map(lambda _: "population", ask_state)

    # -- identity -------------------------------------------------------------------------
    def fingerprint(self) -> dict[str, Any]:
        """The configuration as JSON-able values: the class name and every field.

        Checkpoints compare it; a field that holds another object is named by its type.
        """
        fields = {f.name: _describe(getattr(self, f.name)) for f in dataclasses.fields(self)}
        return {"strategy": type(self).__name__, **fields}

    def __repr__(self) -> str:
        shown = [f"{f.name}={getattr(self, f.name)!r}" for f in dataclasses.fields(self)
                 if f.repr and not _is_default(f, getattr(self, f.name))]
        return f"{type(self).__name__}({', '.join(shown)})"


@dataclasses.dataclass(frozen=True, repr=False)
class Wrapper(Strategy):
    """A strategy around ``inner`` that hands it the protocol and its configuration
    (``num_components``, ``lr_mu``, ...); a subclass overrides what it changes
    (:class:`jpgpe.transforms.Transformed`, :class:`jpgpe.adaptive.AdaptivePi`)."""

    inner: Strategy

    @property
    def Hyperparams(self):  # noqa: N802 - the protocol's name
        return self.inner.Hyperparams

    num_params = property(lambda self: self.inner.num_params)
    init_interval = property(lambda self: self.inner.init_interval)
    population_size = property(lambda self: self.inner.population_size)

    def default_hyperparams(self):
        return self.inner.default_hyperparams()

    def check_hyperparams(self, hyperparams) -> None:
        self.inner.check_hyperparams(hyperparams)

    def init(self, key: Array, hyperparams=None, mean=None):
        return self.inner.init(key, hyperparams, mean)

    def ask(self, key: Array, state):
        return self.inner.ask(key, state)

    def center(self, state) -> Array:
        return self.inner.center(state)

    def sample_axes(self) -> dict[str, int]:
        return self.inner.sample_axes()

    def ask_state_axes(self, ask_state):
        return self.inner.ask_state_axes(ask_state)

    def _guarded_tell(self, state, ask_state, batch):
        return self.inner._guarded_tell(state, ask_state, batch)

    def __getattr__(self, name):
        if name.startswith("__") or name in type(self).__dataclass_fields__:
            raise AttributeError(name)
        return getattr(self.inner, name)


def _is_default(field: dataclasses.Field, value) -> bool:
    return field.default is not dataclasses.MISSING and value == field.default


def _describe(value):
    """A JSON-able, process-independent description of a field value."""
    if isinstance(value, Strategy):
        return value.fingerprint()
    if isinstance(value, (tuple, list)):
        return [_describe(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if dataclasses.is_dataclass(value):
        return {"type": type(value).__name__,
                **{f.name: _describe(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    return getattr(value, "name", type(value).__name__)


# ------------------------------------------------------------------------- the registry
@dataclasses.dataclass(frozen=True)
class Entry:
    """A registered strategy: its class, the paper's display name, the file-name stem, and
    small example configurations (constructor keywords) that the contract tests build."""

    cls: type
    label: str
    slug: str
    examples: Mapping[str, Mapping[str, Any]]

    @property
    def name(self) -> str:
        return self.cls.__name__


_REGISTRY: dict[str, Entry] = {}


def register(*, label: str | None = None, slug: str | None = None,
             examples: Mapping[str, Mapping[str, Any]] | None = None):
    """Class decorator: add a :class:`Strategy` subclass to the registry under its name.

    ``examples`` maps a suffix (``""`` for the main one) to constructor keywords of a small
    instance with 6 parameters; the shared contract tests run every example.
    """
    def add(cls):
        if not (isinstance(cls, type) and issubclass(cls, Strategy)):
            raise TypeError(f"register() takes a Strategy subclass, got {cls!r}")
        name = cls.__name__
        if name in _REGISTRY and _REGISTRY[name].cls is not cls:
            raise ValueError(f"a strategy named {name!r} is registered already")
        _REGISTRY[name] = Entry(cls, label or name, slug or name.lower(),
                                MappingProxyType({k: MappingProxyType(dict(v)) for k, v in
                                                  (examples or {"": {}}).items()}))
        return cls
    return add


def registered() -> Mapping[str, Entry]:
    """Every registered strategy, by class name, in registration order (read-only)."""
    return MappingProxyType(_REGISTRY)
