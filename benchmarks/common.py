"""Timing and output conventions of the jpgpe benchmarks (``python -m benchmarks.<name>``).

Every benchmark script in this package:

* describes the machine it ran on (:func:`machine_info`: CPU model and cores, JAX backend
  and devices, library versions, UTC date; from :mod:`tools.reporting`);
* separates compile time from run time: a compiled function is timed once as a warm-up
  (compile + first run) and then ``repeats`` times; it reports the **median** and the
  inter-quartile range of those repeats, never the minimum;
* when it compares variants, interleaves their repeats (A, B, C, A, B, C, ...) so that
  noise from other work on a shared machine hits every variant alike, and quotes ratios
  measured side by side in one process;
* prints a table (:mod:`tools.reporting`) and writes
  ``benchmarks/results/<name>-<backend>.json`` (or ``--out``).

The update the benchmarks time is jpgpe's own (:mod:`jpgpe.loop.steps`); the strategies'
settings come from :mod:`experiments.paper`. Nothing here assumes a CPU: the same scripts run
unchanged on a GPU backend.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from tools import reporting

ROOT = reporting.REPO_ROOT
RESULTS = Path(__file__).resolve().parent / "results"
#: the distributions whose versions a result records (None where not installed)
VERSIONED = ("jax", "jaxlib", "jpgpe", "optax", "numpy", "evosax")


# -- the machine ------------------------------------------------------------------------
def jpgpe_source() -> dict:
    """Where the imported jpgpe lives, and whether it differs from its checkout's HEAD."""
    import jpgpe

    folder = Path(jpgpe.__file__).resolve().parent
    info = {"path": str(folder), "git_commit": reporting.git("rev-parse", "--short", "HEAD",
                                                             cwd=folder)}
    if info["git_commit"] is not None:
        info["uncommitted_changes"] = bool(reporting.git("status", "--porcelain", "--", ".",
                                                         cwd=folder))
    if os.environ.get("JPGPE_SNAPSHOT_OF"):  # a copy made with `git archive <commit> jpgpe`
        info["snapshot_of_commit"] = os.environ["JPGPE_SNAPSHOT_OF"]
    return info


def machine_info() -> dict:
    """What the numbers were measured on, under the keys of the benchmark JSON files.

    An adapter over :func:`tools.reporting.machine_info` (which names the CPU
    ``cpu`` and the backend ``jax_backend``): the benchmark files keep ``cpu_model`` and
    ``backend``, and add the date, versions, git commit and the imported jpgpe's source.
    """
    m = reporting.machine_info()
    return {
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu_model": m["cpu"],
        "cpu_count": m["cpu_count"],
        "cpu_usable": m["cpu_usable"],
        "platform": m["platform"],
        "python": platform.python_version(),
        "backend": m["jax_backend"],
        "devices": m["devices"],
        "num_devices": m["num_devices"],
        "versions": {d: reporting.version_of(d) for d in VERSIONED},
        "x64": m["x64"],
        "xla_flags": m["xla_flags"],
        "git_commit": reporting.git_commit(),
        "jpgpe_source": jpgpe_source(),
    }


def describe_machine(info: dict | None = None) -> str:
    """One line: CPU, cores, backend and devices, jax versions, date."""
    info = info or machine_info()
    v = info["versions"]
    return (f"{info['cpu_model']} ({info['cpu_usable']}/{info['cpu_count']} cores usable), "
            f"backend {info['backend']} {info['devices']}, jax {v['jax']}, jaxlib {v['jaxlib']}, "
            f"{info['date_utc']}")


def backend() -> str:
    import jax

    return jax.default_backend()


# -- the workload ---------------------------------------------------------------------------
def strategy(name: str, num_params: int, *, rates: str = "fig2", **kwargs):
    """Strategy ``name`` (any spelling of :func:`jpgpe.presets.algorithm_name`) on
    Rastrigin's box, K = ``paper.NUM_COMPONENTS``, one pair unless ``num_pairs`` is given.

    ``rates``: ``"fig2"``, the paper's Fig. 2 step sizes (MPGPE at twice PGPE's), or
    ``"standard"`` (:data:`experiments.paper.STANDARD_RATES`, the constructors' defaults).
    ``kwargs`` go to the constructor (``num_pairs``, the ES population, ...).
    """
    from jpgpe import presets
    from experiments import paper

    name = presets.algorithm_name(name)
    table = {"fig2": paper.FIGURES["fig2"].rates.get(name, {}),
             "standard": paper.STANDARD_RATES}[rates]
    return paper.build(name, num_params, paper.RASTRIGIN_INTERVAL,
                         **{**paper.rates_for(name, table), **kwargs})


def init_states(strategy, key, num_runs: int):
    """Per-run initial states and loop keys, both with leading axis ``num_runs``.

    The keys are made as :func:`jpgpe.optimize` makes them (:func:`jpgpe.loop.keys.run_keys`).
    """
    import jax

    from jpgpe.loop.keys import run_keys

    init_keys, loop_keys = run_keys(key, num_runs)
    return jax.jit(jax.vmap(strategy.init))(init_keys), loop_keys


def bare_runs(strategy, fitness_fn, num_updates: int, unroll: int = 1):
    """``(states, keys) -> states``: :func:`jpgpe.loop.steps.bare_loop` vmapped over runs."""
    import jax

    from jpgpe.loop import steps

    return jax.vmap(steps.bare_loop(strategy, fitness_fn, num_updates, unroll))


def compiled_runs(strategy, fitness_fn, num_updates: int, num_runs: int, key, unroll: int = 1):
    """``(call, compile_s)``: :func:`bare_runs` from fresh states, compiled as ``optimize``
    compiles its loop (:func:`jpgpe.platforms.cpu_lowerings`); ``call()`` runs it."""
    from jpgpe import platforms

    states, keys = init_states(strategy, key, num_runs)
    with platforms.cpu_lowerings():
        compiled, compile_s = compile_jit(bare_runs(strategy, fitness_fn, num_updates, unroll),
                                          states, keys)
    return (lambda: compiled(states, keys)), compile_s


FITNESS_CHOICES = ("fast", "reference")


def rastrigin_fn(name: str):
    """The Rastrigin implementation named by ``--fitness``."""
    from jpgpe.tasks import rastrigin as ras

    return {"fast": ras.rastrigin, "reference": ras.rastrigin_reference}[name]


# -- timing -------------------------------------------------------------------------------
def block(x):
    """Wait for every array of a pytree (asynchronous dispatch)."""
    import jax

    return jax.block_until_ready(x)


def stats(times: Sequence[float]) -> dict:
    """Median, quartiles and IQR of a list of seconds (the numbers the tables quote)."""
    t = np.asarray(times, dtype=float)
    q1, med, q3 = np.percentile(t, [25, 50, 75])
    return {"median_s": float(med), "q1_s": float(q1), "q3_s": float(q3),
            "iqr_s": float(q3 - q1), "repeats": int(t.size),
            "all_s": [round(float(x), 6) for x in t]}


def compile_jit(fn: Callable, *args, static_argnums=()):
    """``jax.jit(fn).lower(*args).compile()``, timed: returns ``(compiled, compile_s)``."""
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(fn, static_argnums=static_argnums).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def enable_compilation_cache() -> str:
    """Turn on JAX's persistent compilation cache in a fresh temporary folder.

    ``jpgpe.optimize`` builds and compiles its chunk afresh on every call; with the cache
    on, a repeated call with the same shapes loads the executable instead of recompiling,
    so its timing is dominated by the run, not by XLA. The folder starts empty: the
    first compilation of every program is still a real one. Returns the folder.
    """
    import tempfile

    from tools.compile_cache import use_compile_cache

    folder = tempfile.mkdtemp(prefix="jpgpe-bench-cache-")
    use_compile_cache(folder)
    return folder


class CompileClock:
    """Seconds JAX spends tracing, lowering and compiling (XLA), summed since it was made.

    Listens to JAX's monitoring events (``/jax/core/compile/*_duration``); ``snapshot()``
    returns the running totals, so a caller subtracts two snapshots to get one phase's
    share: ``trace_s``, ``lower_s``, ``backend_compile_s`` and the number of XLA compiles.
    """

    EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
              "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
              "/jax/core/compile/backend_compile_duration": "backend_compile_s"}

    def __init__(self):
        from jax import monitoring

        self.totals = dict.fromkeys(self.EVENTS.values(), 0.0) | {"compiles": 0}
        monitoring.register_event_duration_secs_listener(self._listen)

    def _listen(self, event: str, seconds: float, **_) -> None:
        name = self.EVENTS.get(event)
        if name is not None:
            self.totals[name] += seconds
            self.totals["compiles"] += name == "backend_compile_s"

    def snapshot(self) -> dict:
        return dict(self.totals)

    @staticmethod
    def since(before: dict, after: dict) -> dict:
        """``after - before`` per field, rounded (seconds to 1 ms)."""
        return {k: round(after[k] - before[k], 3) if k != "compiles" else after[k] - before[k]
                for k in after}


def interleaved(calls: Mapping[str, Callable[[], object]], repeats: int,
                warmup: int = 1) -> dict[str, dict]:
    """Time several zero-argument callables with interleaved repeats (A, B, A, B, ...).

    Each callable is first called ``warmup`` times (untimed, after compilation these
    calls still pay first-touch costs). Returns ``{name: stats(...)}``.
    """
    for _ in range(warmup):
        for fn in calls.values():
            block(fn())
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, fn in calls.items():
            t0 = time.perf_counter()
            block(fn())
            times[name].append(time.perf_counter() - t0)
    return {name: stats(t) for name, t in times.items()}


def paired_ratio(a: Sequence[float], b: Sequence[float]) -> dict:
    """Median and IQR of the per-repeat ratios a_i / b_i of interleaved timings."""
    r = np.asarray(a, float) / np.asarray(b, float)
    q1, med, q3 = np.percentile(r, [25, 50, 75])
    return {"median": float(med), "q1": float(q1), "q3": float(q3)}


def rate_rows(timed: Mapping[str, dict], info: Mapping[str, dict], evals: int,
              updates: int) -> list[dict]:
    """One row per variant of :func:`interleaved` timings of ``updates`` updates and
    ``evals`` evaluations: ``variant``, its ``info``, the stats, evaluations/s, µs/update."""
    return [{"variant": name, **info[name], **st, "evals_per_timing": evals,
             "evals_per_s": evals / st["median_s"], "us_per_update": 1e6 * st["median_s"] / updates}
            for name, st in timed.items()]


def print_ratios(ratios: Mapping[str, dict], width: int = 32) -> None:
    """Print ``{name: paired_ratio(...)}`` as ``name  median  [q1, q3]`` lines."""
    print("\nratios of evaluations/s (median of per-repeat ratios [q1, q3]):")
    for k, r in ratios.items():
        print(f"  {k:{width}s} {r['median']:.3f}  [{r['q1']:.3f}, {r['q3']:.3f}]")


# -- command line, output -------------------------------------------------------------------
def parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the options every benchmark shares."""
    p = argparse.ArgumentParser(description=description,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="CI-sized run (seconds)")
    p.add_argument("--repeats", type=int, default=None, help="timed repeats per variant")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default benchmarks/results/<name>-<backend>.json;"
                        " a folder puts that file name in it)")
    return p


def add_fitness_option(p: argparse.ArgumentParser) -> None:
    """``--fitness``: jpgpe's Rastrigin (polynomial cos, the default) or the textbook one."""
    p.add_argument("--fitness", choices=FITNESS_CHOICES, default="fast",
                   help="Rastrigin used by every variant: jpgpe's (cos by range reduction and a "
                        "polynomial, the default) or 'reference' (jnp.cos, as other libraries "
                        "write it; slow on CPUs)")


def output_path(name: str, out: Path | None) -> Path:
    """``--out`` resolved: a ``.json`` path as given, a folder joined with the default name."""
    default = f"{name}-{backend()}.json"
    if out is None:
        return RESULTS / default
    out = Path(out)
    if out.suffix.lower() != ".json":  # a folder
        return out / default
    return out


def write_json(name: str, payload: dict, out: Path | None = None) -> Path:
    """Write ``{"benchmark": name, "machine": machine_info(), **payload}``; returns the path."""
    doc = {"benchmark": name, "machine": machine_info(), **payload}
    return reporting.write_json(output_path(name, out), doc, allow_nan=True)
