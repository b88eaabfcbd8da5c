"""Every platform- or batch-dependent implementation choice of jpgpe, in one place.

Algorithms and tasks describe *what* they compute and offer equivalent formulations of
the same result; this module decides *which* formulation runs on which platform or batch
size. The choices change speed only, never the maths (each alternative is tested to give
the same values). The measurements behind them are in ``docs/PERFORMANCE.md``.

Choices:

* :func:`take_components` -- selecting one component's value per parameter:
  ``"gather"`` on CPUs, ``"one_hot"`` (a masked sum) on other platforms.
* :func:`scan_unroll` -- time steps per loop iteration of a simulator's ``lax.scan``:
  by simulator, platform and batch size, from :data:`TWIN_GPU_UNROLL`.
* :func:`cpu_lowerings` -- while jpgpe's loops are compiled, JAX's threefry (every
  ``jax.random`` draw) is lowered for CPUs as JAX lowers it for GPUs: straight-line code,
  the same bits, where JAX's CPU default is a loop of five rounds per draw.

Platform choices are made when XLA lowers the program (``lax.platform_dependent``, or for
:func:`cpu_lowerings` a lowering rule that only CPUs use), so one traced function runs the
right formulation on whichever device it is compiled for.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import threading
from typing import Callable

import jax

#: the formulation of ``distributions.take_components`` per platform ("cpu", "default")
TAKE_COMPONENTS = {"cpu": "gather", "default": "one_hot"}

#: analytic pendulum on accelerators: ``(largest batch, unroll)`` rows; the last row
#: (limit None) takes every larger batch
TWIN_GPU_UNROLL = ((2**18, 16), (None, 4))


def per_platform(*args, cpu: Callable, default: Callable):
    """``cpu(*args)`` when compiled for a CPU, ``default(*args)`` elsewhere."""
    return jax.lax.platform_dependent(*args, cpu=cpu, default=default)


def take_components(forms: dict[str, Callable], values, components):
    """Run the formulation of :data:`TAKE_COMPONENTS` for the platform.

    Args:
      forms: ``{"gather": fn, "one_hot": fn}``, equivalent functions of
        ``(values, components)``.
    """
    return per_platform(values, components, cpu=forms[TAKE_COMPONENTS["cpu"]],
                        default=forms[TAKE_COMPONENTS["default"]])


def scan_unroll_for(simulator: str, batch: int, platform: str) -> int:
    """The unroll that ``scan_unroll="auto"`` resolves to for a batch on a platform.

    CPUs: 1 for every simulator. Accelerators: MJX 1; the analytic twin by
    :data:`TWIN_GPU_UNROLL`.
    """
    if platform == "cpu" or simulator != "analytic":
        return 1
    for limit, unroll in TWIN_GPU_UNROLL:
        if limit is None or batch <= limit:
            return unroll
    raise AssertionError("TWIN_GPU_UNROLL must end with a row of limit None")


def scan_unroll(fn: Callable, simulator: str, batch: int, *args):
    """``fn(unroll, *args)`` with the unroll of :func:`scan_unroll_for` for the platform.

    ``fn`` is traced once per distinct unroll (once when CPU and accelerator agree).
    """
    cpu, other = (scan_unroll_for(simulator, batch, p) for p in ("cpu", "gpu"))
    if cpu == other:
        return fn(cpu, *args)
    return per_platform(*args, cpu=functools.partial(fn, cpu),
                        default=functools.partial(fn, other))


def _threefry_cpu_rule():
    """``(CPU lowering table, threefry primitive, JAX's straight-line rule)``, or None
    where this JAX does not lay them out so (then nothing is changed)."""
    try:
        from jax._src.interpreters import mlir

        try:
            from jax._src.random import threefry2x32 as threefry
        except ImportError:  # where older JAX versions keep it
            from jax._src import prng as threefry
        table = mlir._platform_specific_lowerings["cpu"]
        primitive = threefry.threefry2x32_p
        # JAX's CPU entry with the straight-line rule in it (its other fields kept)
        rule = dataclasses.replace(table[primitive], rule=threefry._threefry2x32_lowering_rule)
        return table, primitive, rule
    except (ImportError, AttributeError, KeyError, TypeError):
        return None


#: what :func:`cpu_lowerings` swaps in (None: this JAX is left as it is)
THREEFRY_CPU = _threefry_cpu_rule()
#: how many :func:`cpu_lowerings` are open (in any thread), and JAX's rule they replaced
_open = {"count": 0, "jax_rule": None, "lock": threading.Lock()}


@contextlib.contextmanager
def cpu_lowerings():
    """While inside, programs compiled for a CPU lower threefry2x32 straight-line (JAX's
    rule for GPUs) instead of as a loop of rounds: the same random bits, fewer and larger
    CPU kernels. JAX's own rule is back when the last open one (of any thread) closes.
    Usable as a decorator."""
    if THREEFRY_CPU is None:
        yield
        return
    table, primitive, rule = THREEFRY_CPU
    with _open["lock"]:
        if _open["count"] == 0:
            _open["jax_rule"] = table.get(primitive)
            table[primitive] = rule
        _open["count"] += 1
    try:
        yield
    finally:
        with _open["lock"]:
            _open["count"] -= 1
            if _open["count"] == 0:
                if _open["jax_rule"] is None:
                    table.pop(primitive, None)
                else:
                    table[primitive] = _open["jax_rule"]
