"""A strategy's twin that takes ``updates.dense_update`` on every update (tests only):
the reference the fused kernel is compared with."""
import functools


@functools.lru_cache(maxsize=None)
def _dense_class(cls):
    return type(f"Dense{cls.__name__}", (cls,), {"fused": property(lambda self: False)})


def dense(strategy):
    """The same configuration as ``strategy`` (a SysMPGPE or PGPE), always on the dense path."""
    twin = object.__new__(_dense_class(type(strategy)))
    twin.__dict__.update(strategy.__dict__)
    return twin
