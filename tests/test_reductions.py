"""jpgpe.reductions: the written-out reductions equal jnp's, and small batches use none."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe import reductions as R

PAIRS = [(R.minimum, jnp.min), (R.maximum, jnp.max), (R.total, jnp.sum), (R.mean, jnp.mean),
         (R.argmax, jnp.argmax)]


def _batches(rows: int) -> jax.Array:
    x = jax.random.normal(jax.random.key(rows), (4000, rows)) * 1e3
    x = x.at[::5, 0].set(-jnp.inf).at[::9, -1].set(jnp.inf)  # no NaN: argmax's contract
    return x.at[::13].set(-jnp.inf).at[::17, :].set(0.0).at[::19, :].set(-0.0)


def _bits(a) -> np.ndarray:
    a = np.asarray(a)
    return a.view(np.uint32) if a.dtype == np.float32 else a


@pytest.mark.parametrize("rows", [1, 2, 3, 8, 9])
@pytest.mark.parametrize("ours,ref", PAIRS)
def test_each_reduction_returns_the_bits_of_jnps(rows, ours, ref):
    x = _batches(rows)
    a, b = jax.jit(jax.vmap(ours))(x), jax.jit(jax.vmap(ref))(x)
    assert a.dtype == b.dtype and np.array_equal(_bits(a), _bits(b))  # -0.0 is not +0.0


@pytest.mark.parametrize("rows", [1, 2, 5, 8, 9])
def test_counts_and_any_are_exact(rows):
    mask = jax.random.bernoulli(jax.random.key(rows), 0.3, (4000, rows))
    assert np.array_equal(jax.vmap(R.count)(mask), mask.sum(-1))
    assert jax.vmap(R.count)(mask).dtype == mask.sum(-1).dtype
    assert np.array_equal(jax.vmap(R.any_true)(mask), mask.any(-1))


def _primitives(fn, x) -> set[str]:
    return {eq.primitive.name for eq in jax.make_jaxpr(fn)(x).jaxpr.eqns}


def test_a_small_batch_is_reduced_without_a_reduction_and_a_large_one_with():
    """The mechanism: one pair's rewards (2 rows) meet no reduce primitive, whose kernel a
    GPU would launch every update; past SMALL rows the jnp reduction is used."""
    reduce_ops = {"reduce_min", "reduce_max", "reduce_sum", "reduce_or", "argmax"}
    small, large = jnp.ones(2), jnp.ones(R.SMALL + 1)
    for fn in (R.minimum, R.maximum, R.total, R.mean, R.argmax, R.count, R.any_true):
        arg = small > 0 if fn in (R.count, R.any_true) else small
        assert not _primitives(fn, arg) & reduce_ops, fn.__name__
    for fn in (R.minimum, R.maximum, R.argmax):
        assert _primitives(fn, large) & reduce_ops, fn.__name__
