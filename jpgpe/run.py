"""The optimisation loop: ``lax.scan`` over updates, ``vmap`` over independent runs.

Updates run in chunks: each chunk is one jit-compiled ``lax.scan`` over ``chunk_length``
updates of all runs at once (``vmap``). Between chunks the host logs one curve point,
advances the progress bar and, when asked, writes a checkpoint. Memory does not grow with
the number of updates: only the logged points are kept.

Devices (``optimize(shard=...)``): ``"runs"`` places the run axis of the carried state on a
one-axis :class:`jax.sharding.Mesh` over the local devices (each device does whole runs);
``"pairs"`` replicates the state and splits every update's samples (the population, its
rewards and the ask-state leaves indexed by sample or pair) over the devices with
``with_sharding_constraint`` inside the jitted chunk, so the fitness evaluations of one
update run in parallel and the sums over pairs in ``tell`` become cross-device reductions.
"""
from __future__ import annotations

import math
import os
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from . import checkpoint as ckpt
from . import validation
from .strategy import Strategy

Array = jax.Array


class OptimizeResult(NamedTuple):
    """What :func:`optimize` returns. Rewards are in the fitness function's own units.

    Attributes:
      best_reward: ``(R,)`` best sample value per run (the lowest when minimising).
      best_params: ``(R, n)`` the sample that achieved it.
      evaluations: ``(L,)`` evaluations per run done at each logged point.
      mean_reward: ``(R, L)`` mean (finite) sample value over the updates since the last point.
      best_so_far: ``(R, L)`` best sample value so far.
      center_reward: ``(R, L)`` value of ``strategy.center(state)`` at each point (these
        extra evaluations are not counted in the budget).
      num_nonfinite: ``(R,)`` NaN/inf values returned by the fitness function.
      final_state: the strategy states, batched over runs (leading axis R).
      final_key: ``(R, 2)`` the runs' PRNG keys after the last update.
      strategy: ``repr`` of the strategy (its static configuration).
      hyperparams: the hyperparameter NamedTuple used, each leaf ``(R,)`` (one per run).
    """

    best_reward: np.ndarray
    best_params: np.ndarray
    evaluations: np.ndarray
    mean_reward: np.ndarray
    best_so_far: np.ndarray
    center_reward: np.ndarray
    num_nonfinite: np.ndarray
    final_state: Any
    final_key: np.ndarray
    strategy: str
    hyperparams: Any


class _Carry(NamedTuple):
    state: Any
    key: Array
    best_reward: Array
    best_params: Array
    num_nonfinite: Array


def _raw_key(key, num_runs: int | None = None) -> Array:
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


def _run_keys(key, num_runs: int) -> tuple[Array, Array]:
    """Initialisation and loop keys of every run.

    One key is split into 2R keys; R per-run keys give each run ``split(key_r)``, so a
    run's result depends only on its own key (seeds stay reproducible in any sweep).
    """
    key = _raw_key(key, num_runs)
    if key.ndim == 1:
        return jnp.split(jax.random.split(key, 2 * num_runs), 2)
    pairs = jax.vmap(lambda k: jax.random.split(k))(key)
    return pairs[:, 0], pairs[:, 1]


def check_fitness_fn(fitness_fn: Callable, population_size: int, num_params: int, dtype) -> None:
    """Eagerly check ``fitness_fn`` maps ``(P, n)`` floats to ``(P,)`` real numbers."""
    if not callable(fitness_fn):
        raise TypeError(f"fitness_fn must be callable, got {type(fitness_fn).__name__}")
    spec = jax.ShapeDtypeStruct((population_size, num_params), dtype)
    out = jax.eval_shape(fitness_fn, spec)
    if not isinstance(out, jax.ShapeDtypeStruct):
        raise TypeError(
            f"fitness_fn must return one array of shape ({population_size},), got {type(out).__name__}"
        )
    if out.shape != (population_size,):
        raise ValueError(
            f"fitness_fn must map a ({population_size}, {num_params}) batch to shape "
            f"({population_size},) (one reward per parameter vector), got {out.shape}"
        )
    if not (jnp.issubdtype(out.dtype, jnp.floating) or jnp.issubdtype(out.dtype, jnp.integer)):
        raise TypeError(f"fitness_fn must return real numbers (float or int), got dtype {out.dtype}")


def _broadcast_hyperparams(strategy: Strategy, hyperparams, num_runs: int):
    if hyperparams is None:
        hyperparams = strategy.default_hyperparams()
    strategy.check_hyperparams(hyperparams)
    out = []
    for name, value in zip(hyperparams._fields, hyperparams):
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full((num_runs,), arr)
        elif arr.shape != (num_runs,):
            raise ValueError(
                f"hyperparameter {name} must be a scalar or have shape (num_runs,) = "
                f"({num_runs},), got {arr.shape}"
            )
        out.append(arr)
    return type(hyperparams)(*out)


def _schedule(num_updates: int, num_log_points: int) -> list[int]:
    """Chunk lengths: at most two distinct lengths (two compilations)."""
    points = min(num_log_points, num_updates)
    length = math.ceil(num_updates / points)
    full, rest = divmod(num_updates, length)
    return [length] * full + ([rest] if rest else [])


#: the layouts of ``optimize(shard=...)`` besides None (one device)
SHARD_LAYOUTS = ("runs", "pairs")


def _shard_layout(shard, shard_runs) -> str | None:
    """``shard`` checked, with the older ``shard_runs=True`` read as ``shard="runs"``."""
    if shard_runs:
        if shard not in (None, "runs"):
            raise ValueError(f"shard_runs=True means shard='runs'; it conflicts with shard={shard!r}")
        shard = "runs"
    if shard is not None and shard not in SHARD_LAYOUTS:
        raise ValueError(f"shard must be None, 'runs' or 'pairs', got {shard!r}")
    return shard


def _sample_sizes(strategy: Strategy, num_devices: int) -> frozenset[int]:
    """Leading sizes that index samples, which ``shard="pairs"`` splits over the devices.

    The population's size and, for symmetric sampling, the number of pairs (the
    perturbations ``(P, n)`` of a ``(2P, n)`` population); each must divide evenly.
    """
    pop = strategy.population_size
    sizes = {"the population (samples per update)": pop}
    if getattr(strategy, "sampling", None) == "symmetric":
        sizes = {"the symmetric pairs per update (num_pairs)": pop // 2, **sizes}
    for what, size in sizes.items():
        if size % num_devices:
            raise ValueError(
                f"shard='pairs' needs {what} divisible by the {num_devices} local devices, "
                f"got {size}; use a multiple of {num_devices}, or shard='runs' or None"
            )
    return frozenset(sizes.values())


def _split_samples(mesh: jax.sharding.Mesh, sizes: frozenset[int]) -> Callable:
    """Constrain every leaf whose leading axis indexes samples to be split over ``mesh``.

    Called on one run's arrays inside ``vmap``: the run axis that vmap adds stays unsplit.
    """
    split = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("pairs"))

    def constrain(x):
        if x.ndim and x.shape[0] in sizes:
            return jax.lax.with_sharding_constraint(x, split)
        return x

    return lambda tree: jax.tree.map(constrain, tree)


def _make_chunk(strategy: Strategy, fitness_fn: Callable, sign: float,
                split: Callable | None = None, unroll: int = 1):
    """One run's chunk: ``lax.scan`` over updates (``unroll`` per loop iteration), then the
    centre's value.

    ``split`` places the population, its ask state and its rewards (None leaves the
    placement to XLA).
    """
    if split is None:
        split = lambda tree: tree  # noqa: E731

    def update(carry: _Carry, _):
        key, key_ask = jax.random.split(carry.key)
        population, ask_state = split(strategy.ask(key_ask, carry.state))
        values = split(jnp.asarray(fitness_fn(population)).astype(population.dtype))
        rewards = sign * values
        finite = jnp.isfinite(rewards)
        state = strategy.tell(carry.state, ask_state, rewards)
        ranked = jnp.where(finite, rewards, -jnp.inf)
        i = jnp.argmax(ranked)
        better = ranked[i] > carry.best_reward
        mean = jnp.sum(jnp.where(finite, rewards, 0.0)) / jnp.maximum(finite.sum(), 1)
        new = _Carry(
            state=state,
            key=key,
            best_reward=jnp.where(better, ranked[i], carry.best_reward),
            best_params=jnp.where(better, population[i], carry.best_params),
            num_nonfinite=carry.num_nonfinite + (~finite).sum(dtype=jnp.int32),
        )
        return new, mean

    def chunk(carry: _Carry, length: int):
        carry, means = jax.lax.scan(update, carry, None, length=length, unroll=unroll)
        centre = strategy.center(carry.state)
        centre_value = jnp.asarray(fitness_fn(centre[None]))[0].astype(centre.dtype)
        return carry, (means.mean(), sign * centre_value)

    return chunk


def optimize(
    strategy: Strategy,
    fitness_fn: Callable[[Array], Array],
    key,
    *,
    num_evaluations: int,
    num_runs: int = 1,
    maximize: bool = True,
    hyperparams=None,
    num_log_points: int = 200,
    progress: bool = True,
    checkpoint_path: str | None = None,
    checkpoint_every: int = 10,
    resume: bool = False,
    shard: str | None = None,
    shard_runs: bool = False,
    unroll: int = 1,
) -> OptimizeResult:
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
      num_log_points: curve points to log (and chunks to run).
      progress: show a progress bar.
      checkpoint_path: write an atomic checkpoint here every ``checkpoint_every`` chunks
        and at the end.
      resume: continue from ``checkpoint_path`` if it exists (the result is identical to an
        uninterrupted run).
      shard: spread the work over all local devices (``jax.sharding``): None (one
        device), ``"runs"`` (the run axis on a device mesh; ``num_runs`` must be divisible
        by the device count; results bit-identical to one device) or ``"pairs"`` (the
        samples of every update and their fitness evaluations split over the devices, the
        state replicated: for few runs with many pairs per update; the population and, for
        symmetric sampling, ``num_pairs`` must be divisible by the device count; the sums
        over pairs become cross-device reductions, so results equal the one-device run's up
        to float rounding).
      shard_runs: the older spelling of ``shard="runs"`` (kept working).
      unroll: updates per iteration of the compiled loop (``lax.scan``'s ``unroll``; static).
        Results are the same as with 1 (up to float rounding where XLA fuses differently).
        On an H100, 8 made the paper protocol's PGPE update 1.5× faster
        (``benchmarks/bench_evosax.py --unroll 8``); on a CPU it mostly adds compile time.

    Returns:
      An :class:`OptimizeResult`. ``L = min(num_log_points, updates)`` points are logged;
      evaluations that do not fill a whole update are not spent.

    Raises:
      TypeError, ValueError: bad configuration, or a ``fitness_fn`` whose output has the
        wrong shape or dtype (checked with ``jax.eval_shape`` before anything runs).
      jpgpe.CheckpointError: ``resume`` from a corrupt checkpoint or one of another run
        (its fingerprint covers the strategy, sizes, hyperparameters, sign and key).

    ``fitness_fn`` is traced inside ``jit`` and ``vmap`` (over runs); it sees one run's
    ``(population_size, num_params)`` batch (with ``shard="pairs"`` one split into equal
    contiguous row blocks, one per device; rows p and P + p of a symmetric pair may lie on
    different devices). The progress bar shows evaluations per run and the best value over
    all runs.

    Example::

        strategy = jpgpe.SysMPGPE(20, (-5.12, 5.12))
        res = jpgpe.optimize(strategy, rastrigin, jax.random.key(0),
                             num_evaluations=50_000, num_runs=10)
        res.best_reward          # (10,)
    """
    if not isinstance(strategy, Strategy):
        raise TypeError(f"strategy must be a jpgpe strategy (PGPE, MPGPE, SysMPGPE, ES), got {type(strategy).__name__}")
    num_evaluations = validation.positive_int("num_evaluations", num_evaluations)
    num_runs = validation.positive_int("num_runs", num_runs)
    num_log_points = validation.positive_int("num_log_points", num_log_points)
    checkpoint_every = validation.positive_int("checkpoint_every", checkpoint_every)
    unroll = validation.positive_int("unroll", unroll)
    pop = strategy.population_size
    if num_evaluations < pop:
        raise ValueError(
            f"num_evaluations={num_evaluations} is less than one update of {type(strategy).__name__} "
            f"({pop} evaluations); allowed: num_evaluations >= {pop}"
        )
    if resume and checkpoint_path is None:
        raise ValueError("resume=True needs a checkpoint_path")
    shard = _shard_layout(shard, shard_runs)
    devices = jax.local_devices()
    if shard == "runs" and num_runs % len(devices):
        raise ValueError(
            f"shard='runs' needs num_runs divisible by the {len(devices)} local devices, "
            f"got {num_runs}"
        )
    sample_sizes = _sample_sizes(strategy, len(devices)) if shard == "pairs" else None
    hp = _broadcast_hyperparams(strategy, hyperparams, num_runs)
    dtype = strategy.dtype or jnp.result_type(float)
    check_fitness_fn(fitness_fn, pop, strategy.num_params, dtype)
    sign = 1.0 if maximize else -1.0

    schedule = _schedule(num_evaluations // pop, num_log_points)
    init_keys, run_keys = _run_keys(key, num_runs)
    states = jax.jit(jax.vmap(strategy.init))(init_keys, hp)
    carry = _Carry(
        state=states,
        key=run_keys,
        best_reward=jnp.full((num_runs,), -jnp.inf, dtype),
        best_params=jnp.zeros((num_runs, strategy.num_params), dtype),
        num_nonfinite=jnp.zeros((num_runs,), jnp.int32),
    )
    num_points = len(schedule)
    logs = {
        "mean_reward": np.full((num_runs, num_points), np.nan),
        "center_reward": np.full((num_runs, num_points), np.nan),
        "best_so_far": np.full((num_runs, num_points), np.nan),
    }
    done = 0
    fingerprint = {
        "strategy": repr(strategy),
        "num_runs": num_runs,
        "num_evaluations": num_evaluations,
        "num_log_points": num_log_points,
        "maximize": bool(maximize),
        "hyperparams": {k: [float(x).hex() for x in v] for k, v in zip(hp._fields, hp)},
        "key": np.asarray(_raw_key(key, num_runs)).tolist(),
    }
    if resume and os.path.exists(checkpoint_path):
        (carry, logs), extra = ckpt.load(checkpoint_path, (carry, logs), fingerprint)
        carry = jax.tree.map(jnp.asarray, carry)
        done = int(extra["chunks_done"])
    split = None
    if shard is not None:
        # "runs": each device holds whole runs; "pairs": every device holds every run's state
        mesh = jax.sharding.Mesh(np.array(devices), (shard,))
        spec = jax.sharding.PartitionSpec("runs") if shard == "runs" else jax.sharding.PartitionSpec()
        carry = jax.device_put(carry, jax.sharding.NamedSharding(mesh, spec))
        if shard == "pairs" and len(devices) > 1:  # (one device: the plain program)
            split = _split_samples(mesh, sample_sizes)

    chunk = _make_chunk(strategy, fitness_fn, sign, split, unroll)
    run_chunk = jax.jit(jax.vmap(chunk, in_axes=(0, None)), static_argnums=1)
    evaluations = np.cumsum(np.asarray(schedule) * pop)
    bar = tqdm(total=int(evaluations[-1]), initial=int(evaluations[done - 1]) if done else 0,
               unit="eval", disable=not progress, desc=type(strategy).__name__, leave=False)
    for i in range(done, num_points):
        carry, (means, centre) = run_chunk(carry, schedule[i])
        logs["mean_reward"][:, i] = sign * np.asarray(means)
        logs["center_reward"][:, i] = sign * np.asarray(centre)
        best = np.asarray(carry.best_reward)
        logs["best_so_far"][:, i] = sign * best
        bar.update(schedule[i] * pop)
        bar.set_postfix(best=f"{sign * best.max():.6g}", refresh=False)
        if checkpoint_path is not None and ((i + 1) % checkpoint_every == 0 or i + 1 == num_points):
            ckpt.save(checkpoint_path, (carry, logs), fingerprint, {"chunks_done": i + 1})
    bar.close()

    return OptimizeResult(
        best_reward=sign * np.asarray(carry.best_reward),
        best_params=np.asarray(carry.best_params),
        evaluations=evaluations,
        mean_reward=logs["mean_reward"],
        best_so_far=logs["best_so_far"],
        center_reward=logs["center_reward"],
        num_nonfinite=np.asarray(carry.num_nonfinite),
        final_state=carry.state,
        final_key=np.asarray(carry.key),
        strategy=repr(strategy),
        hyperparams=hp,
    )
