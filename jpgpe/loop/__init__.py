"""The optimisation loop: ``lax.scan`` over updates, ``vmap`` over independent runs.

Modules, one job each: :mod:`~jpgpe.loop.checks` (eager argument checks),
:mod:`~jpgpe.loop.keys` (per-run PRNG keys), :mod:`~jpgpe.loop.steps` (the compiled update
and chunk, shared with the benchmarks and tests), :mod:`~jpgpe.loop.layouts` (devices and
sharding), :mod:`~jpgpe.loop.results` (log buffers and the result),
:mod:`~jpgpe.loop.optimize` (the loop users call), :mod:`~jpgpe.loop.together` (several
strategies in one loop).
"""
from .optimize import optimize
from .results import OptimizeResult
from .steps import ask_evaluate_tell, bare_loop, make_chunk
from .together import optimize_together

__all__ = ["optimize", "optimize_together", "OptimizeResult", "ask_evaluate_tell", "bare_loop",
           "make_chunk"]
