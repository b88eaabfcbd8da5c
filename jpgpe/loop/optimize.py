"""``optimize``: independent runs of a strategy on a fitness function, logged and resumable.

Updates run in chunks, one per log point: a chunk is a ``lax.scan`` over updates of all
runs at once (``vmap``, :mod:`jpgpe.loop.steps`) whose point of the curves is written on
the device. Chunks run in equal compiled segments dispatched ahead of the device
(:mod:`jpgpe.loop.driver`), one program per call; after each segment the host advances
the progress bar and, when asked, writes a checkpoint. The compiled programs are reused by
later calls with the same configuration (:mod:`jpgpe.loop.programs`). Memory does not grow
with the number of updates: only the logged points are kept.
"""
from __future__ import annotations

import functools
import os
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import checkpoint as ckpt
from .. import platforms, pytrees
from .. import validation
from . import checks, driver, fitness, keys, layouts, programs, results, steps, stopping, warm
from . import progress as progress_bar

Array = jax.Array


@platforms.cpu_lowerings()
def optimize(strategy, fitness_fn: Callable[[Array], Array], key, *, num_evaluations: int,
             num_runs: int = 1, maximize: bool = True, hyperparams=None,
             num_log_points: int = 200, progress: bool = True,
             checkpoint_path: str | None = None, checkpoint_every: int = 10,
             resume: bool = False, shard: str | None = None, unroll: int = 1,
             known_optimum=None, warm_start=None, callback: Callable | None = None,
             stop_when=None) -> results.OptimizeResult:
    """Run ``num_runs`` independent optimisations of ``fitness_fn`` with ``strategy``.

    Args:
      strategy: a jpgpe strategy (PGPE, MPGPE, SysMPGPE, ES, ...).
      fitness_fn: maps a ``(P, num_params)`` batch to ``(P,)`` values, jit-able.
      key: one PRNG key (run r uses an independent key derived from it), or ``num_runs``
        keys (shape ``(R,)`` typed or ``(R, 2)`` raw), one per run.
      num_evaluations: budget of fitness evaluations per run; the loop does
        ``num_evaluations // strategy.population_size`` updates.
      num_runs: independent runs, vmapped.
      maximize: True to maximise ``fitness_fn`` (the paper's convention); False to minimise
        it (the strategy then maximises −fitness; results stay in fitness units).
      hyperparams: the strategy's hyperparameter NamedTuple; each leaf a scalar or a
        ``(num_runs,)`` array of per-run values (a meta-parameter sweep in one call).
      num_log_points: curve points to log (and chunks to run): ``min(num_log_points,
        updates)`` chunks of equal length (within one update).
      progress: show a progress bar.
      checkpoint_path: write an atomic checkpoint here every ``checkpoint_every`` chunks
        and at the end; an existing file is an error unless ``resume``.
      resume: continue from ``checkpoint_path`` if it exists (the result is identical to an
        uninterrupted run; on a GPU, for a stateful fitness, only where XLA runs
        deterministic kernels: ``XLA_FLAGS=--xla_gpu_deterministic_ops=true``, see
        :data:`jpgpe.loop.programs.COMPILER_OPTIONS`).
      shard: spread the work over all local devices: None (one device), ``"runs"`` (whole
        runs per device; ``num_runs`` divisible by the device count; bit-identical states;
        ``center_reward`` up to the last bit)
        or ``"pairs"`` (every update's samples split over the devices, for few runs with
        many pairs; the strategy's sample axes divisible by the device count; equal to one
        device up to float rounding). See :mod:`jpgpe.loop.layouts`.
      unroll: updates per iteration of the compiled loop (``lax.scan``'s ``unroll``;
        static); the same results up to float rounding where XLA fuses differently.
      known_optimum: the best attainable fitness value in the fitness function's units (the
        maximum when maximising, the minimum when minimising; a scalar or one per run): the
        known m of the paper's reward normalisation (Sec. II-G). Sets the strategy's
        ``max_reward`` (which is in its maximised units, ``sign * fitness``).
      warm_start: the :class:`OptimizeResult` of an earlier call of this strategy with
        ``num_runs`` runs: the runs continue from its final states, keys, best values and
        fitness state, with its hyperparameters unless ``hyperparams`` is given, for
        ``num_evaluations`` more evaluations (``evaluations`` counts on from its last;
        extending a finished run gives the states one longer call would have).
      callback: called on the host after every segment of chunks (about
        ``driver.SEGMENTS`` per call, and at every checkpoint) with a
        :class:`jpgpe.loop.stopping.LogPoints` of every point logged so far; returning
        True ends the call there. The compiled loop is the same with or without it.
      stop_when: a target value in fitness units (a number, or one per run): the call ends
        after the first segment in which every run's best value has reached it (at least
        it when maximising, at most when minimising); ``result.evaluations_to(target)``
        tells each run's evaluations at its first point there.

    Returns:
      An :class:`OptimizeResult`. ``L = min(num_log_points, updates)`` points are logged
      (fewer where ``callback`` or ``stop_when`` ended the call early: the points done);
      evaluations that do not fill a whole update are not spent.

    Raises:
      TypeError, ValueError: bad configuration, or a ``fitness_fn`` whose output has the
        wrong shape or dtype (checked with ``jax.eval_shape`` before anything runs).
      FileExistsError: ``checkpoint_path`` exists and ``resume`` is False.
      jpgpe.CheckpointError: ``resume`` from a corrupt checkpoint or one of another run
        (its fingerprint covers the strategy, sizes, hyperparameters, sign and key).

    ``fitness_fn`` is traced inside ``jit`` and ``vmap`` (over runs); it sees one run's
    ``(population_size, num_params)`` batch (with ``shard="pairs"`` split into equal
    contiguous row blocks, one per device; rows p and P + p of a symmetric pair may lie on
    different devices). The progress bar shows evaluations per run and the best value over
    all runs.

    Example::

        strategy = jpgpe.SysMPGPE(20, (-5.12, 5.12))
        res = jpgpe.optimize(strategy, rastrigin, jax.random.key(0),
                             num_evaluations=50_000, num_runs=10)
        res.best_reward          # (10,)
    """
    strategy, fitness_fn = pytrees.unwrap(strategy, fitness_fn)
    strategy = checks.check_strategy(strategy)
    num_evaluations = checks.check_budget(strategy, num_evaluations)
    num_runs = validation.positive_int("num_runs", num_runs)
    num_log_points = validation.positive_int("num_log_points", num_log_points)
    checkpoint_every = validation.positive_int("checkpoint_every", checkpoint_every)
    unroll = validation.positive_int("unroll", unroll)
    if not isinstance(maximize, (bool, np.bool_)):
        raise TypeError(f"maximize must be True or False, got {maximize!r}")
    if resume and checkpoint_path is None:
        raise ValueError("resume=True needs a checkpoint_path")
    if checkpoint_path is not None and not resume and os.path.exists(checkpoint_path):
        raise FileExistsError(f"checkpoint_path {checkpoint_path!r} exists: pass resume=True "
                              "to continue that run, or remove it or give another path")
    layouts.check_layout(shard, strategy, num_runs, len(jax.local_devices()))
    if warm_start is not None:
        warm.check(warm_start, strategy, num_runs, maximize)
        hyperparams = warm_start.hyperparams if hyperparams is None else hyperparams
    target = stopping.check_target(stop_when, num_runs)
    sign = 1.0 if maximize else -1.0
    hp = checks.with_known_optimum(strategy, checks.per_run_hyperparams(
        strategy, hyperparams, num_runs), known_optimum, sign)
    dtype = strategy.dtype
    schedule = checks.schedule(num_evaluations // strategy.population_size, num_log_points)
    progs = programs.programs(strategy, fitness_fn, sign, shard, num_runs, unroll)
    if not progs.checked:
        fitness.check(progs.fitness, strategy.population_size, strategy.num_params, dtype,
                      steps.center_in_batch(progs.fitness, progs.layout))
        progs.checked.append(True)

    carry, curves = first_carry(progs, strategy, key, num_runs, hp, len(schedule), warm_start,
                                sign)
    saver = _Checkpointer(checkpoint_path, checkpoint_every, len(schedule), lambda: _fingerprint(
        strategy, progs, key, hp, warm_start, num_runs=num_runs, maximize=bool(maximize),
        num_evaluations=num_evaluations, num_log_points=num_log_points))
    carry, curves, done = saver.restore(carry, curves) if resume else (carry, curves, 0)
    carry, curves = progs.layout.place_carry((carry, curves))

    before = warm.evaluations_done(warm_start)
    evaluations = before + np.cumsum(np.asarray(schedule) * strategy.population_size)
    bar = progress_bar.Progress(type(strategy).__name__, evaluations,
                                int(evaluations[done - 1]) if done else before, sign,
                                progress, checkpoint_path if done else None)

    stopper = stopping.Stopper(callback, target, sign, evaluations)

    def on_done(seg: driver.Segment) -> bool:
        bar.advance(seg.stop, seg.carry.best_reward)
        stop = stopper(seg)
        saver.after_segment(seg.stop, seg.carry, seg.curves, stop)
        return stop

    size = saver.segment_size(done)
    segment = functools.partial(progs.segment, *checks.chunk_shape(schedule), size)
    if not (done and stopper.done(carry.best_reward)):  # a resumed run that had stopped
        carry, curves, done = driver.run_segments(segment, carry, curves, schedule, size,
                                                  done, on_done)
    bar.close(int(evaluations[done - 1]) if done < len(schedule) else None)
    return results.make_result(carry, curves, evaluations[:done], sign, strategy, hp,
                               progs.center(carry.state), _last_center(progs, carry, done,
                                                                       len(schedule)))


def _last_center(progs, carry, done: int, num_chunks: int):
    """The last point's centre values where a call that ended early left them to the
    next update's batch (a stateful fitness), else None."""
    if done == num_chunks or not steps.center_in_batch(progs.fitness, progs.layout):
        return None
    return progs.end_center(carry)


def first_carry(progs, strategy, key, num_runs, hp, num_points, warm_start, sign):
    """``(carry, curves)`` before this call's first update: fresh runs, or a warm start's
    end; NaN curves of ``num_points`` points."""
    raw = keys.raw_key(key, num_runs)  # checked even where a warm start brings its keys
    if warm_start is not None:
        return (warm.carry_from(warm_start, sign, strategy.dtype),
                results.empty_curves(num_runs, num_points, strategy.dtype))
    return progs.start(raw, hp, num_points)


def _fingerprint(strategy, progs, key, hp, warm_start, **sizes) -> dict:
    """What a checkpoint must match to be resumed by this call."""
    return dict(
        format=ckpt.FORMAT, strategy=strategy.fingerprint(), fitness=progs.fitness.kind, **sizes,
        hyperparams={k: [float(x).hex() for x in v] for k, v in zip(hp._fields, hp)},
        key=np.asarray(keys.raw_key(key, sizes["num_runs"])).tolist(),
        warm_start=None if warm_start is None else np.asarray(warm_start.final_key).tolist())


class _Checkpointer:
    """Writes ``(carry, curves)`` every ``every`` chunks and after the last; restores them.
    ``fingerprint()`` is called only where there is a checkpoint."""

    def __init__(self, path, every: int, num_chunks: int, fingerprint: Callable[[], dict]):
        self.path, self.every, self.num_chunks = path, every, num_chunks
        self.fingerprint = None if path is None else fingerprint()

    def restore(self, carry, curves):
        """``(carry, curves, chunks done)`` from the checkpoint, or the inputs and 0."""
        if not os.path.exists(self.path):
            return carry, curves, 0
        (carry, curves), extra = ckpt.load(self.path, (carry, curves), self.fingerprint)
        carry, curves = jax.tree.map(jnp.asarray, (carry, curves))
        return carry, curves, int(extra["chunks_done"])

    def segment_size(self, done: int) -> int:
        """Chunks per segment from ``done`` chunks on: segments end at every checkpoint."""
        return driver.segment_size(self.num_chunks, None if self.path is None else self.every,
                                   done)

    def after_segment(self, done: int, carry, curves, final: bool = False) -> None:
        """Write a checkpoint at every ``every`` chunks, at the end, and where ``final``."""
        if self.path is not None and (final or done % self.every == 0
                                      or done == self.num_chunks):
            ckpt.save(self.path, (carry, curves), self.fingerprint, {"chunks_done": done})
