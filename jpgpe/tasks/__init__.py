"""Benchmark tasks: fitness functions mapping ``(P, n)`` parameter batches to ``(P,)`` rewards.

``rastrigin`` (Sec. III-A) and ``pendulum`` (Sec. III-B, simulated in MuJoCo MJX) are
imported lazily so that ``import jpgpe`` does not load MuJoCo.
"""
import importlib

__all__ = ["rastrigin", "pendulum"]


def __getattr__(name):
    if name in __all__:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
