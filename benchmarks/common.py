"""Shared helpers of the jpgpe benchmarks: machine description, timing, tables, JSON.

Every benchmark script in this folder:

* describes the machine it ran on (:func:`machine_info`: CPU model and cores, JAX backend
  and devices, library versions, UTC date);
* separates compile time from run time: a compiled function is timed once as a warm-up
  (compile + first run) and then ``repeats`` times; it reports the **median** and the
  inter-quartile range of those repeats, never the minimum;
* when it compares variants, interleaves their repeats (A, B, C, A, B, C, ...) so that
  noise from other work on a shared machine hits every variant alike, and quotes ratios
  measured side by side in one process;
* prints a table and writes ``benchmarks/results/<name>-<backend>.json`` (or ``--out``).

Nothing here assumes a CPU: the same scripts run unchanged on a GPU backend.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path(__file__).resolve().parent / "results"
if str(ROOT) not in sys.path:  # run as `python benchmarks/x.py` from anywhere; appended, so
    sys.path.append(str(ROOT))  # a jpgpe on PYTHONPATH (e.g. a snapshot) still wins


# -- the machine ------------------------------------------------------------------------
def _cpu_model() -> str:
    from experiments.common import cpu_model  # one implementation for experiments and benchmarks

    return cpu_model()


def _version(module: str) -> str | None:
    try:
        from importlib import metadata

        return metadata.version(module)
    except Exception:  # noqa: BLE001 - not installed, or no metadata
        return None


def _git(*args: str, cwd=ROOT) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(cwd), *args], capture_output=True, text=True,
                             timeout=10)
        return out.stdout.strip() if out.returncode == 0 else None
    except Exception:  # noqa: BLE001
        return None


def _jpgpe_source() -> dict:
    """Where the imported jpgpe lives, and whether it differs from the checkout's HEAD."""
    import jpgpe

    folder = Path(jpgpe.__file__).resolve().parent
    info = {"path": str(folder), "git_commit": _git("rev-parse", "--short", "HEAD", cwd=folder)}
    if info["git_commit"] is not None:
        info["uncommitted_changes"] = bool(_git("status", "--porcelain", "--", ".", cwd=folder))
    if os.environ.get("JPGPE_SNAPSHOT_OF"):  # a copy made with `git archive <commit> jpgpe`
        info["snapshot_of_commit"] = os.environ["JPGPE_SNAPSHOT_OF"]
    return info


def machine_info() -> dict:
    """What the numbers were measured on: CPU, cores, JAX backend and devices, versions."""
    import jax

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count()
    devices = jax.devices()
    return {
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "backend": jax.default_backend(),
        "devices": [f"{d.platform}:{getattr(d, 'device_kind', '?')}" for d in devices],
        "num_devices": len(devices),
        "versions": {m: _version(m) for m in ("jax", "jaxlib", "jpgpe", "optax", "numpy", "evosax")},
        "x64": bool(jax.config.jax_enable_x64),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "git_commit": _git("rev-parse", "--short", "HEAD"),
        "jpgpe_source": _jpgpe_source(),
    }


def backend() -> str:
    import jax

    return jax.default_backend()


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

    import jax

    folder = tempfile.mkdtemp(prefix="jpgpe-bench-cache-")
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return folder


def time_call(fn: Callable, *args) -> float:
    """Seconds for one call of ``fn(*args)``, blocked until its outputs are ready."""
    t0 = time.perf_counter()
    block(fn(*args))
    return time.perf_counter() - t0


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


FITNESS_CHOICES = ("fast", "reference")


def add_fitness_option(p: argparse.ArgumentParser) -> None:
    """``--fitness``: jpgpe's Rastrigin (polynomial cos, the default) or the textbook one."""
    p.add_argument("--fitness", choices=FITNESS_CHOICES, default="fast",
                   help="Rastrigin used by every variant: jpgpe's (cos by range reduction and a "
                        "polynomial, the default) or 'reference' (jnp.cos, as other libraries "
                        "write it; slow on CPUs)")


def rastrigin_fn(name: str):
    """The Rastrigin implementation named by ``--fitness``."""
    from jpgpe.tasks import rastrigin as ras

    return {"fast": ras.rastrigin, "reference": ras.rastrigin_reference}[name]


def output_path(name: str, out: Path | None) -> Path:
    default = f"{name}-{backend()}.json"
    if out is None:
        return RESULTS / default
    out = Path(out)
    if out.suffix.lower() != ".json":  # a folder
        return out / default
    return out


def write_json(name: str, payload: dict, out: Path | None = None) -> Path:
    """Write ``{"benchmark": name, "machine": machine_info(), **payload}``; returns the path."""
    path = output_path(name, out)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"benchmark": name, "machine": machine_info(), **payload}
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, default=_jsonable) + "\n")
    os.replace(tmp, path)
    return path


def _jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return str(x)


def fmt(x, digits: int = 3) -> str:
    """Compact number formatting for tables (engineering-ish)."""
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, (int, np.integer)) and abs(x) < 10**6:
        return str(int(x))
    x = float(x)
    if x != x:
        return "nan"
    if x == 0:
        return "0"
    if 1e-2 <= abs(x) < 1e5:
        return f"{x:.{digits}g}"
    return f"{x:.{digits - 1}e}"


def print_table(rows: Iterable[Mapping], columns: Sequence[str], title: str | None = None) -> str:
    """Print (and return) a plain text table of ``rows`` restricted to ``columns``."""
    rows = list(rows)
    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = []
    if title:
        lines.append(title)
    lines.append("  ".join(c.rjust(w) for c, w in zip(columns, widths)))
    lines.append("  ".join("-" * w for w in widths))
    for row in cells:
        lines.append("  ".join(v.rjust(w) for v, w in zip(row, widths)))
    text = "\n".join(lines)
    print(text, flush=True)
    return text


def describe_machine(info: dict | None = None) -> str:
    info = info or machine_info()
    v = info["versions"]
    return (f"{info['cpu_model']} ({info['cpu_usable']}/{info['cpu_count']} cores usable), "
            f"backend {info['backend']} {info['devices']}, jax {v['jax']}, jaxlib {v['jaxlib']}, "
            f"{info['date_utc']}")


# -- the workloads shared by several benchmarks ------------------------------------------------
def bare_scan(strategy, fitness_fn, num_updates: int, unroll: int = 1):
    """``(states, keys) -> (states, keys)``: ``num_updates`` ask/evaluate/tell steps per run.

    The strategies' own verbs in a plain ``lax.scan`` (``unroll`` updates per loop
    iteration; no logging, no best-so-far
    tracking), vmapped over the leading run axis of ``states`` and ``keys``. Jit it.
    """
    import jax

    def step(carry, _):
        state, key = carry
        key, k_ask = jax.random.split(key)
        population, ask_state = strategy.ask(k_ask, state)
        state = strategy.tell(state, ask_state, fitness_fn(population))
        return (state, key), None

    def one_run(state, key):
        return jax.lax.scan(step, (state, key), None, length=num_updates, unroll=unroll)[0]

    return jax.vmap(one_run)


def init_states(strategy, key, num_runs: int):
    """Per-run initial states and loop keys, both with leading axis ``num_runs``."""
    import jax

    k_init, k_loop = jax.random.split(key)
    states = jax.jit(jax.vmap(strategy.init))(jax.random.split(k_init, num_runs))
    return states, jax.random.split(k_loop, num_runs)
