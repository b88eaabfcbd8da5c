"""JAX's persistent compilation cache, on for every program: shared by the experiments'
``--compile-cache`` and the benchmarks' timings."""
from __future__ import annotations

from pathlib import Path


def use_compile_cache(folder: Path | str | None) -> None:
    """Turn on JAX's persistent compilation cache in ``folder`` (created), for every
    program however quick its compilation; None leaves JAX's setting as it is."""
    if folder is None:
        return
    import jax

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
