"""The three kinds of fitness ``optimize`` accepts, seen through one interface.

* plain: ``fitness_fn(params) -> values``;
* keyed: ``fitness_fn(params, key) -> values`` -- a callable with two required positional
  parameters; it gets a fresh key every update (and for every logged centre value);
* stateful: an object with ``init_state(key) -> state`` and
  ``evaluate(params, key, state) -> (values, state)`` (a :class:`jpgpe.rl.EnvTask`); the
  state is carried from update to update, per run, and checkpointed with the rest.

``params`` is one run's ``(P, n)`` batch, ``values`` its ``(P,)`` real numbers. A stateful
fitness evaluates the search centre (the logged centre reward) in the same call as the
population (one rollout call instead of two), except where ``shard="pairs"`` splits the
samples: with its method ``evaluate_with_center(params, center, key, state) -> (values,
center value, state)`` where it has one (an EnvTask's, which gives the centre its own
episode count), else as a last row ``P + 1`` of ``evaluate``. Every kind becomes a
:class:`Fitness` whose ``evaluate`` has the stateful signature.
"""
from __future__ import annotations

import inspect
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

#: the kinds of fitness, as :attr:`Fitness.kind` names them
KINDS = ("plain", "keyed", "stateful")


class Fitness(NamedTuple):
    """A fitness seen by the loop.

    ``evaluate(params, key, state) -> (values, state)``, ``init_state(key) -> state``
    (``()`` for plain and keyed ones), ``evaluate_with_center(params, center, key, state)
    -> (values, center value, state)`` (``P`` may be 0). ``uses_key``: whether
    ``evaluate`` reads ``key`` (plain fitness functions get none, so their runs draw exactly
    the keys they always did).
    """

    evaluate: Callable
    init_state: Callable
    kind: str
    source: Any
    evaluate_with_center: Callable

    @property
    def uses_key(self) -> bool:
        return self.kind != "plain"


def _required_positional(fn) -> int | None:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(p.kind in kinds and p.default is inspect.Parameter.empty
               for p in sig.parameters.values())


def kind_of(fitness_fn) -> str:
    """``"stateful"``, ``"keyed"`` or ``"plain"`` (see the module docstring)."""
    if callable(getattr(fitness_fn, "evaluate", None)) and callable(
            getattr(fitness_fn, "init_state", None)):
        return "stateful"
    if not callable(fitness_fn):
        raise TypeError("fitness_fn must be callable (params) or (params, key), or have "
                        f"init_state and evaluate methods; got {type(fitness_fn).__name__}")
    return "keyed" if _required_positional(fitness_fn) == 2 else "plain"


def as_fitness(fitness_fn) -> Fitness:
    """``fitness_fn`` of any kind as a :class:`Fitness`."""
    kind = kind_of(fitness_fn)
    if kind == "stateful":
        evaluate, init_state = fitness_fn.evaluate, fitness_fn.init_state
    elif kind == "keyed":
        evaluate, init_state = (lambda params, key, state: (fitness_fn(params, key), state),
                                _no_state)
    else:
        evaluate, init_state = lambda params, key, state: (fitness_fn(params), state), _no_state
    with_center = getattr(fitness_fn, "evaluate_with_center", None) if kind == "stateful" \
        else None
    return Fitness(evaluate, init_state, kind, fitness_fn,
                   with_center if callable(with_center) else _center_as_last_row(evaluate))


def _center_as_last_row(evaluate: Callable) -> Callable:
    """``evaluate_with_center`` that evaluates the centre as one more row of the batch."""
    def evaluate_with_center(params, center, key, state):
        values, state = evaluate(jnp.concatenate([params, center[None]]), key, state)
        return values[:-1], values[-1], state

    return evaluate_with_center


def _no_state(key):
    return ()


def check(fitness: Fitness, population_size: int, num_params: int, dtype,
          with_center: bool = False) -> None:
    """Check by ``jax.eval_shape`` that ``(P, n)`` floats map to ``(P,)`` real numbers (and,
    ``with_center``, that ``evaluate_with_center`` gives one more for the centre) and that
    a stateful fitness returns a state of the structure it started from.

    An error raised while tracing the user's function is re-raised with the batch it got.
    """
    spec = jax.ShapeDtypeStruct((population_size, num_params), dtype)
    center = jax.ShapeDtypeStruct((num_params,), dtype)
    key = jax.ShapeDtypeStruct((2,), jnp.uint32)
    try:
        state = jax.eval_shape(fitness.init_state, key)
        if with_center:
            values, value, new_state = jax.eval_shape(fitness.evaluate_with_center, spec,
                                                      center, key, state)
            _check_values(value, (), num_params)
        else:
            values, new_state = jax.eval_shape(fitness.evaluate, spec, key, state)
    except Exception as e:  # noqa: BLE001 - any error of the user's code, with context
        raise _with_context(e, f"fitness_fn failed on a ({population_size}, {num_params}) "
                               f"{jnp.dtype(dtype).name} batch (num_params={num_params})") from e
    _check_values(values, (population_size,), num_params)
    if jax.tree.structure(new_state) != jax.tree.structure(state):
        raise ValueError("fitness_fn.evaluate must return a state of the structure "
                         f"init_state gives, got {jax.tree.structure(new_state)} for "
                         f"{jax.tree.structure(state)}")


def _with_context(error: Exception, context: str) -> Exception:
    """``error`` of the same type with ``context`` in front of its message, where the
    type allows it (else a RuntimeError)."""
    try:
        return type(error)(f"{context}: {error}")
    except Exception:  # noqa: BLE001 - exception types with other constructors
        return RuntimeError(f"{context}: {type(error).__name__}: {error}")


def _check_values(out, shape: tuple, num_params: int) -> None:
    what = "one value for the centre" if shape == () else "one reward per parameter vector"
    if not isinstance(out, jax.ShapeDtypeStruct):
        raise TypeError(f"fitness_fn must return one array of shape {shape}, "
                        f"got {type(out).__name__}")
    if out.shape != shape:
        raise ValueError(
            f"fitness_fn must map a ({shape[0] if shape else 1}, {num_params}) batch to shape "
            f"{shape} ({what}), got {out.shape}")
    if not (jnp.issubdtype(out.dtype, jnp.floating) or jnp.issubdtype(out.dtype, jnp.integer)):
        raise TypeError(f"fitness_fn must return real numbers (float or int), got dtype {out.dtype}")
