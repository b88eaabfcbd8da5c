"""Reductions over one update's batch of rewards, written out elementwise for small batches.

On a GPU every reduction is a kernel of its own, launched once per update. Over the few
rewards of a small batch (at most :data:`SMALL`) the same value computed as a chain of
elementwise operations on the batch's entries is instead computed inside the kernels that
read it: one pair's update then runs no reduction over its rewards at all. Each function
returns exactly what the ``jnp`` reduction it names returns (sums are written out only
where every order of adding gives the same bits: integer counts, and two floats).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

Array = jax.Array

#: batches up to this size are reduced by elementwise operations
SMALL = 8


def _chain(op, x: Array, reduce):
    """``op`` folded over the rows of ``x`` (small batches) or ``reduce(x)``."""
    if x.shape[0] > SMALL:
        return reduce(x)
    return functools.reduce(op, [x[k] for k in range(x.shape[0])])


def minimum(x: Array) -> Array:
    """``jnp.min(x)``."""
    return _chain(jnp.minimum, x, jnp.min)


def maximum(x: Array) -> Array:
    """``jnp.max(x)``."""
    return _chain(jnp.maximum, x, jnp.max)


def any_true(mask: Array) -> Array:
    """``jnp.any(mask)``."""
    return _chain(jnp.logical_or, mask, jnp.any)


def count(mask: Array) -> Array:
    """``jnp.sum(mask)``: how many entries are true (exact in any order)."""
    dtype = jax.eval_shape(jnp.sum, mask).dtype
    return _chain(jnp.add, mask.astype(dtype), jnp.sum)


def total(x: Array) -> Array:
    """``jnp.sum(x)`` of floats, written out for two rows (the one order-free case)."""
    if x.shape[0] != 2:
        return jnp.sum(x)
    s = x[0] + x[1]
    return jnp.where(s == 0, jnp.zeros((), x.dtype), s)  # jnp.sum starts at +0: never -0


def mean(x: Array) -> Array:
    """``jnp.mean(x)``."""
    if x.shape[0] != 2:
        return jnp.mean(x)
    return total(x) / jnp.asarray(x.shape[0], x.dtype)


def argmax(x: Array) -> Array:
    """``jnp.argmax(x)`` of a batch without NaN: the first index of the largest entry."""
    if x.shape[0] > SMALL:
        return jnp.argmax(x)
    best, index = x[0], jnp.zeros((), jnp.int32)
    for k in range(1, x.shape[0]):
        larger = x[k] > best
        best, index = jnp.where(larger, x[k], best), jnp.where(larger, k, index)
    return index
