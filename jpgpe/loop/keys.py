"""PRNG keys of a set of runs: one key for all, or one per run."""
from __future__ import annotations

import jax
import jax.numpy as jnp

Array = jax.Array


def raw_key(key, num_runs: int | None = None) -> Array:
    """Raw uint32 key data: one key ``(2,)``, or with ``num_runs`` also per-run keys ``(R, 2)``."""
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    allowed = [(2,)] + ([(num_runs, 2)] if num_runs is not None else [])
    if key.shape not in allowed or key.dtype != jnp.uint32:
        raise TypeError(
            "key must be one PRNG key (jax.random.key or PRNGKey) or num_runs of them, "
            f"got {key.dtype}{tuple(key.shape)}"
        )
    return key


def run_keys(key, num_runs: int) -> tuple[Array, Array]:
    """Initialisation and loop keys of every run, each ``(R, 2)``.

    One key is split into 2R keys; R per-run keys give each run ``split(key_r)``, so a
    run's result depends only on its own key (seeds stay reproducible in any sweep).
    """
    key = raw_key(key, num_runs)
    if key.ndim == 1:
        return jnp.split(jax.random.split(key, 2 * num_runs), 2)
    pairs = jax.vmap(lambda k: jax.random.split(k))(key)
    return pairs[:, 0], pairs[:, 1]
