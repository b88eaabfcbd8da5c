"""Pytree parameters: any strategy searching a pytree of float arrays (a flax or equinox
parameter dict) instead of a flat vector.

:func:`pytree` wraps a strategy and a template pytree; the wrapper's verbs take and give
pytrees shaped like the template, while the strategy inside keeps searching flat
``(num_params,)`` vectors (the fast path, unchanged)::

    params = {"w": jnp.zeros((3, 2)), "b": jnp.zeros(2)}
    strategy = jpgpe.pytree(jpgpe.SysMPGPE(8, (-1, 1), num_pairs=4), params)
    state = strategy.init(key, mean=params)                 # mean: a pytree like params
    population, ask_state = strategy.ask(key, state)        # {"b": (8, 2), "w": (8, 3, 2)}
    state = strategy.tell(state, ask_state, rewards)        # rewards (8,), as before
    best = strategy.center(state)                           # {"b": (2,), "w": (3, 2)}

The flat vector is ``jax.flatten_util.ravel_pytree`` of the pytree (leaves in
``jax.tree_util`` order); :meth:`PytreeStrategy.unflatten` casts it back to each leaf's
dtype. ``jpgpe.optimize`` takes the wrapper and a fitness of pytree batches (leaves with a
leading axis ``P``) through :func:`unwrap`. A wrapper holds the template's structure, shapes
and dtypes, not its arrays, so equal strategies of equal templates compare and hash equal
and share compiled programs.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from .loop import fitness as fitness_kinds
from .strategy import Strategy

Array = jax.Array


@dataclasses.dataclass(frozen=True, repr=False)
class PytreeStrategy:
    """``inner`` searching pytrees of the structure ``treedef`` with leaves of ``shapes``
    and ``dtypes`` (build it with :func:`pytree`).

    Attributes:
      inner: the strategy of flat ``(num_params,)`` vectors.
      treedef: the template's ``jax.tree_util`` structure.
      shapes: every leaf's shape, in leaf order.
      dtypes: every leaf's floating dtype, in leaf order.
    """

    inner: Strategy
    treedef: Any
    shapes: tuple[tuple[int, ...], ...]
    dtypes: tuple[Any, ...]

    def __post_init__(self):
        if not isinstance(self.inner, Strategy):
            raise TypeError("pytree() wraps a jpgpe strategy of flat vectors (PGPE, MPGPE, "
                            f"SysMPGPE, ES, ...), got {type(self.inner).__name__}")
        object.__setattr__(self, "shapes", tuple(tuple(int(d) for d in s) for s in self.shapes))
        object.__setattr__(self, "dtypes", tuple(jnp.dtype(d) for d in self.dtypes))
        self._check_leaves()
        object.__setattr__(self, "_unravel", _unravel_of(self.treedef, self.shapes, self.dtypes))

    def _check_leaves(self) -> None:
        paths = _paths(self.treedef)
        if not len(paths) == len(self.shapes) == len(self.dtypes):
            raise ValueError(f"{self.treedef} has {len(paths)} leaves, got {len(self.shapes)} "
                             f"shapes and {len(self.dtypes)} dtypes")
        if not paths:
            raise ValueError("the template has no array leaves: nothing to search")
        for path, dtype in zip(paths, self.dtypes):
            if not jnp.issubdtype(dtype, jnp.floating):
                raise TypeError(f"template leaf {path} must be a floating-point array, got "
                                f"dtype {dtype}")
        if self.size != self.inner.num_params:
            raise ValueError(
                f"{type(self.inner).__name__} has num_params={self.inner.num_params} but the "
                f"template has {self.size} parameters ({self._layout()}); build the strategy "
                f"with num_params={self.size}")

    # -- the template ---------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Parameters in one pytree: the sum of the leaves' sizes."""
        return sum(math.prod(s) for s in self.shapes)

    @property
    def flat_dtype(self):
        """The dtype of :meth:`flatten`'s vectors: the leaves' dtypes promoted."""
        return jnp.result_type(*self.dtypes)

    def _layout(self) -> str:
        specs = [f"{d.name}{list(s)}" for s, d in zip(self.shapes, self.dtypes)]
        return ", ".join(f"{p}: {s}" for p, s in zip(_paths(self.treedef), specs))

    def __repr__(self) -> str:
        return f"pytree({self.inner!r}, {{{self._layout()}}})"

    # -- the inner strategy's sizes -------------------------------------------------------
    @property
    def population_size(self) -> int:
        """Pytrees per ``ask`` (the inner strategy's population)."""
        return self.inner.population_size

    @property
    def num_params(self) -> int:
        """Length of the flat vectors the inner strategy searches (:attr:`size`)."""
        return self.inner.num_params

    def default_hyperparams(self):
        """The inner strategy's hyperparameter NamedTuple."""
        return self.inner.default_hyperparams()

    # -- the verbs ------------------------------------------------------------------------
    def init(self, key: Array, hyperparams=None, mean=None):
        """The inner strategy's fresh state; ``mean``: None (its own start) or a pytree like
        the template (no leading axes) that the search starts from."""
        if mean is not None:
            mean = self._flatten(mean, "mean", batched=False)
        return self.inner.init(key, hyperparams, mean)

    def ask(self, key: Array, state):
        """``(population, ask_state)``: ``population`` a pytree like the template whose
        leaves have a leading ``population_size`` axis; ``ask_state`` as the inner one's."""
        population, ask_state = self.inner.ask(key, state)
        return self.unflatten(population), ask_state

    def tell(self, state, ask_state, rewards):
        """The inner strategy's ``tell``: ``rewards`` ``(population_size,)``, maximised."""
        return self.inner.tell(state, ask_state, rewards)

    def center(self, state):
        """The search centre as a pytree like the template (leading axes for a batch of
        states, e.g. ``OptimizeResult.final_state``)."""
        return self.unflatten(self.inner.center(state))

    # -- the two views --------------------------------------------------------------------
    def flatten(self, tree) -> Array:
        """The flat vectors ``(*batch, num_params)`` of a pytree like the template whose
        leaves may share leading axes ``batch``."""
        return self._flatten(tree, "tree", batched=True)

    def _flatten(self, tree, name: str, batched: bool) -> Array:
        batch = self._batch_shape(tree, name, batched)
        return _over_leading(lambda t: ravel_pytree(t)[0], tree, len(batch))

    def unflatten(self, flat):
        """The pytree of flat vectors ``(*batch, num_params)``: leaves ``(*batch, *shape)``
        in the template's dtypes (e.g. of ``OptimizeResult.center_params``)."""
        flat = jnp.asarray(flat)
        if flat.ndim < 1 or flat.shape[-1] != self.size:
            raise ValueError(f"flat parameters must have shape (..., {self.size}) (the "
                             f"template's size), got {flat.shape}")
        return _over_leading(self._unravel, flat.astype(self.flat_dtype), flat.ndim - 1)

    def _batch_shape(self, tree, name: str, batched: bool) -> tuple[int, ...]:
        """The leading axes that ``tree``'s leaves share, or a ValueError naming the leaf
        (or the structure) that differs from the template."""
        with_paths, treedef = jax.tree_util.tree_flatten_with_path(tree)
        if treedef != self.treedef:
            raise ValueError(_structure_message(name, self.treedef, treedef))
        batch = None
        for (path, leaf), shape in zip(with_paths, self.shapes):
            got = jnp.shape(leaf)
            lead = got[:len(got) - len(shape)]
            where = f"{name} leaf {jax.tree_util.keystr(path)}"
            if got[len(lead):] != shape or (lead and not batched):
                after = " after leading batch axes" if batched else ""
                raise ValueError(f"{where} must have the template's shape {shape}{after}, "
                                 f"got {got}")
            if batch not in (None, lead):
                raise ValueError(f"{where} has leading axes {lead}, the leaves before it "
                                 f"{batch}; every leaf needs the same ones")
            batch = lead
        return batch


def pytree(strategy: Strategy, template) -> PytreeStrategy:
    """``strategy`` searching pytrees like ``template``.

    Args:
      strategy: a jpgpe strategy with ``num_params`` equal to the template's size.
      template: a pytree whose leaves are floating-point arrays, ``jax.ShapeDtypeStruct``
        objects or Python floats; only its structure, shapes and dtypes are kept.

    Raises:
      TypeError: a leaf that is not a floating-point array, or a strategy that is not one.
      ValueError: an empty template, or one whose size is not ``strategy.num_params``.
    """
    if isinstance(strategy, PytreeStrategy):
        raise TypeError("the strategy already searches pytrees; wrap its .inner strategy")
    with_paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    specs = [_leaf_spec(jax.tree_util.keystr(path), leaf) for path, leaf in with_paths]
    return PytreeStrategy(strategy, treedef, tuple(s for s, _ in specs),
                          tuple(d for _, d in specs))


def _leaf_spec(path: str, leaf) -> tuple[tuple[int, ...], Any]:
    """``(shape, dtype)`` of a template leaf: an array, a ShapeDtypeStruct or a float."""
    if isinstance(leaf, float):
        return (), jnp.result_type(float)
    if not (hasattr(leaf, "shape") and hasattr(leaf, "dtype")):
        raise TypeError(
            f"template leaf {path} must be a floating-point array, got {type(leaf).__name__}; "
            "keep only the arrays to search (e.g. equinox.partition(model, "
            "equinox.is_inexact_array))")
    return tuple(leaf.shape), jax.dtypes.canonicalize_dtype(leaf.dtype)


def _unravel_of(treedef, shapes, dtypes) -> Callable:
    """``ravel_pytree``'s unravel function for pytrees of these leaves, traced abstractly
    (no array of the template's size is made; the function holds only sizes and dtypes)."""
    specs = treedef.unflatten([jax.ShapeDtypeStruct(s, d) for s, d in zip(shapes, dtypes)])
    found = []
    jax.eval_shape(lambda tree: found.append(ravel_pytree(tree)[1]), specs)
    return found[0]


def _paths(treedef) -> list[str]:
    """Every leaf's ``keystr`` path in a structure."""
    tree = treedef.unflatten([0] * treedef.num_leaves)
    return [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]


def _structure_message(name: str, want, got) -> str:
    want_paths, got_paths = _paths(want), _paths(got)
    missing = ", ".join(p for p in want_paths if p not in got_paths) or "none"
    extra = ", ".join(p for p in got_paths if p not in want_paths) or "none"
    if missing != "none" or extra != "none":
        return (f"{name} must have the template's structure; missing leaves: {missing}; "
                f"unexpected leaves: {extra}")
    return f"{name} must have the template's structure {want}, got {got}"


def _over_leading(fn: Callable, x, axes: int):
    """``fn`` mapped over the first ``axes`` axes of every leaf of ``x``."""
    for _ in range(axes):
        fn = jax.vmap(fn)
    return fn(x)


# ------------------------------------------------------------------------- optimize
@dataclasses.dataclass(frozen=True)
class FlatFitness:
    """A fitness of pytree batches seen as one of flat ``(P, num_params)`` batches (plain:
    ``fitness_fn(tree)``). Equal inputs compare and hash equal, so ``optimize`` calls share
    compiled programs."""

    fitness_fn: Callable
    strategy: PytreeStrategy

    def __call__(self, params):
        return self.fitness_fn(self.strategy.unflatten(params))


@dataclasses.dataclass(frozen=True)
class KeyedFlatFitness(FlatFitness):
    """:class:`FlatFitness` of a keyed ``fitness_fn(tree, key)``."""

    def __call__(self, params, key):
        return self.fitness_fn(self.strategy.unflatten(params), key)


@dataclasses.dataclass(frozen=True)
class StatefulFlatFitness(FlatFitness):
    """:class:`FlatFitness` of a stateful fitness (``init_state``, ``evaluate``), whose
    ``evaluate`` gets pytree batches."""

    def init_state(self, key):
        return self.fitness_fn.init_state(key)

    def evaluate(self, params, key, state):
        return self.fitness_fn.evaluate(self.strategy.unflatten(params), key, state)


_FLAT = {"plain": FlatFitness, "keyed": KeyedFlatFitness, "stateful": StatefulFlatFitness}


def unwrap(strategy, fitness_fn) -> tuple[Any, Any]:
    """``(strategy, fitness_fn)`` as ``optimize`` runs them: a :class:`PytreeStrategy`
    becomes its inner strategy and ``fitness_fn`` (of pytree batches, any kind of
    :mod:`jpgpe.loop.fitness`) a fitness of flat batches; anything else is returned as is.
    ``OptimizeResult`` then holds flat vectors: ``strategy.unflatten(result.center_params)``.
    """
    if not isinstance(strategy, PytreeStrategy):
        return strategy, fitness_fn
    return strategy.inner, _FLAT[fitness_kinds.kind_of(fitness_fn)](fitness_fn, strategy)
