"""Kernels per update of the bare step loop and of ``optimize``'s compiled segment.

200-D Rastrigin, 100 vmapped runs, one pair per update, ``E`` evaluations per run
(default 2000: 1000 updates for PGPE, 200 log points), the paper's Fig. 2 step sizes.
Two counts, side by side:

* **static** (any backend): the optimised HLO of each compiled program, read as a
  program of kernels: every instruction of the entry computation and of the bodies of
  its loops that launches work (a fusion, a copy, a custom call, any unfused op; not a
  parameter, tuple, bitcast or constant), loops multiplied by their known trip counts.
  Divided by the updates the program runs. On a GPU each counted instruction is one
  kernel launch; on a CPU one thunk.
* **trace** (``--trace``, GPU): the device kernels that ``jax.profiler`` records during
  one timed call, per update, with the GPU time they took (a CPU has no device kernels
  to count).

    python -m benchmarks.kernels_per_update                 # static counts, 1000 updates
    python -m benchmarks.kernels_per_update --trace --dump DIR   # + profiler trace, HLO text
"""
from __future__ import annotations

import collections
import glob
import gzip
import json
import os
import re
import tempfile

import numpy as np

from benchmarks import common
from experiments import paper

FIG2 = paper.FIGURES["fig2"]
NAMES = ("PGPE", "SysMPGPE")

#: HLO opcodes that launch nothing
FREE = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant", "after-all",
        "partition-id", "replica-id", "opt-barrier", "add-dependency"}
_HEADER = re.compile(r"^(?:ENTRY )?%?([\w.\-]+) \(.*\{\s*$")
#: an instruction: its result type (a shape, or a tuple of shapes and tuples) and opcode
_INSTR = re.compile(r"^\s+(?:ROOT )?%?[\w.\-]+ = (?:\((?:[^()]|\([^()]*\))*\)|\S+) "
                    r"([\w\-]+)\((.*)$")


def computations(hlo: str) -> tuple[dict, str]:
    """``({name: [(opcode, rest of line)]}, entry name)`` of an HLO module's text."""
    comps, entry, current = {}, None, None
    for line in hlo.splitlines():
        head = _HEADER.match(line)
        if head and not line.startswith(" "):
            current = head.group(1)
            comps[current] = []
            if line.startswith("ENTRY"):
                entry = current
        elif line.startswith("}"):
            current = None
        elif current is not None:
            m = _INSTR.match(line)
            if m:
                comps[current].append((m.group(1), m.group(2)))
    return comps, entry


def _attr(rest: str, name: str) -> str | None:
    m = re.search(rf"\b{name}=%?([\w.\-]+)", rest)
    return m.group(1) if m else None


def kernel_count(comps: dict, name: str) -> tuple[float, int]:
    """``(kernels, loops without a known trip count)`` one run of computation ``name``
    launches (a call counts what it calls, a conditional its most expensive branch)."""
    kernels, unknown = 0.0, 0
    for op, rest in comps[name]:
        if op in FREE:
            continue
        if op == "while":
            body, cond = _attr(rest, "body"), _attr(rest, "condition")
            trips = re.search(r'"known_trip_count":\{"n":"(\d+)"', rest)
            k_body, u_body = kernel_count(comps, body)
            if trips:
                kernels += int(trips.group(1)) * k_body
                unknown += u_body
            else:  # unknown trip count: count one iteration, condition included
                k_cond, _ = kernel_count(comps, cond)
                kernels += k_body + k_cond
                unknown += 1 + u_body
        elif op == "call" and _attr(rest, "to_apply") in comps:
            k_call, u_call = kernel_count(comps, _attr(rest, "to_apply"))
            kernels += k_call
            unknown += u_call
        elif op == "conditional":
            branches = re.findall(r"%?([\w.\-]+)", _branches(rest))
            counts = [kernel_count(comps, b) for b in branches if b in comps]
            kernels += 1 + max(c[0] for c in counts)
            unknown += max(c[1] for c in counts)
        else:
            kernels += 1
    return kernels, unknown


def _branches(rest: str) -> str:
    m = re.search(r"branch_computations=\{([^}]*)\}", rest)
    if m:
        return m.group(1)
    return " ".join(filter(None, (_attr(rest, "true_computation"),
                                  _attr(rest, "false_computation"))))


def static_count(hlo: str) -> dict:
    comps, entry = computations(hlo)
    kernels, unknown = kernel_count(comps, entry)
    return {"kernels": kernels, "unknown_trip_loops": unknown}


# -- the programs ---------------------------------------------------------------------------
def programs_of(name: str, evals: int, runs: int, dim: int, key, unroll: int = 1) -> dict:
    """``{label: (compiled, call, updates)}``: the bare loop and optimize's segment, both
    with ``unroll`` updates per loop iteration."""
    import jax

    import jpgpe
    from jpgpe import platforms
    from jpgpe.loop import checks, driver, programs
    from jpgpe.loop.optimize import first_carry
    from jpgpe.tasks.rastrigin import rastrigin

    s = common.strategy(name, dim)
    updates = evals // s.population_size
    states, keys = common.init_states(s, key, runs)
    with platforms.cpu_lowerings():  # as optimize compiles its loop
        bare = jax.jit(common.bare_runs(s, rastrigin, updates, unroll)).lower(states,
                                                                               keys).compile()
    out = {f"{name} bare": (bare, lambda: bare(states, keys), updates)}

    progs = programs.programs(s, rastrigin, 1.0, None, runs, unroll)
    hp = checks.per_run_hyperparams(s, None, runs)
    lengths = checks.schedule(updates, 200)
    size = driver.segment_size(len(lengths))
    carry, curves = first_carry(progs, s, key, runs, hp, len(lengths), None, 1.0)
    args = (*checks.chunk_shape(lengths), size)
    with platforms.cpu_lowerings():
        seg = progs.segment.lower(*args, carry, curves, np.int32(0),
                                  np.asarray(lengths[:size], np.int32), np.bool_(False)).compile()

    def whole_call():  # what the trace sees: every program of one call
        return jpgpe.optimize(s, rastrigin, key, num_evaluations=evals, num_runs=runs,
                              progress=False, unroll=unroll).best_reward

    out[f"{name} optimize"] = (seg, whole_call, updates * size // len(lengths))
    return out


# -- the profiler trace ---------------------------------------------------------------------
def trace_events(trace_dir: str):
    """``(events, device pids)`` of the newest perfetto trace under ``trace_dir``, or None
    if it has no device (GPU) process."""
    files = glob.glob(os.path.join(trace_dir, "**", "*.trace.json.gz"), recursive=True)
    if not files:
        return None
    with gzip.open(max(files, key=os.path.getmtime)) as f:
        events = json.load(f)["traceEvents"]
    device = {e["pid"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"
              and "/device:GPU" in str(e.get("args", {}).get("name", ""))}
    return (events, device) if device else None


def device_kernels(events, device) -> dict:
    """``{kernel name: [count, total µs]}`` of the device events."""
    out = collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        if e.get("ph") == "X" and e.get("pid") in device:
            out[e["name"]][0] += 1
            out[e["name"]][1] += float(e.get("dur", 0.0))
    return out


def timeline(events, device, top: int = 25) -> dict:
    """When the device worked: the span from its first kernel's start to its last one's
    end, the time it was idle inside that span (and in gaps over 10 µs), and the host
    events (XLA thunks, dispatches) with the most total time."""
    spans = sorted((float(e["ts"]), float(e["ts"]) + float(e.get("dur", 0.0)))
                   for e in events if e.get("ph") == "X" and e.get("pid") in device)
    idle, long_gaps, long_total, end = 0.0, 0, 0.0, spans[0][1]
    for start, stop in spans[1:]:
        gap = start - end
        if gap > 0:
            idle += gap
            if gap > 10.0:
                long_gaps, long_total = long_gaps + 1, long_total + gap
        end = max(end, stop)
    host = collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        if e.get("ph") == "X" and e.get("pid") not in device:
            host[e["name"]][0] += 1
            host[e["name"]][1] += float(e.get("dur", 0.0))
    ranked = sorted(host.items(), key=lambda kv: -kv[1][1])[:top]
    return {"span_us": end - spans[0][0], "idle_us": idle, "gaps_over_10us": long_gaps,
            "gaps_over_10us_total_us": long_total,
            "host": {k: [c, round(t, 1)] for k, (c, t) in ranked}}


def traced(call, updates: int) -> dict | None:
    import jax

    call()  # warm (compiled, cached)
    with tempfile.TemporaryDirectory() as d:
        with jax.profiler.trace(d, create_perfetto_trace=True):
            jax.block_until_ready(call())
        found = trace_events(d)
    if found is None:
        return None
    kernels = device_kernels(*found)
    total = sum(c for c, _ in kernels.values())
    busy = sum(t for _, t in kernels.values())
    top = sorted(kernels.items(), key=lambda kv: -kv[1][0])
    return {"kernels_per_update": total / updates, "busy_us_per_update": busy / updates,
            "kernels": {k: [c / updates, t / max(c, 1)] for k, (c, t) in top},
            "timeline": timeline(*found)}


def main(argv=None):
    import jax

    p = common.parser(__doc__)
    p.add_argument("--evals", type=int, default=2000, help="evaluations per run")
    p.add_argument("--runs", type=int, default=FIG2.runs)
    p.add_argument("--dim", type=int, default=FIG2.num_params)
    p.add_argument("--strategies", default=",".join(NAMES))
    p.add_argument("--unroll", type=int, default=1, help="updates per loop iteration (1)")
    p.add_argument("--trace", action="store_true", help="also count kernels in a profiler trace")
    p.add_argument("--dump", default=None, help="write each program's optimised HLO here")
    args = p.parse_args(argv)
    print(f"# kernels per update: {args.dim}-D Rastrigin, {args.runs} runs, E = {args.evals}, "
          f"unroll {args.unroll}")
    print("#", common.describe_machine(), flush=True)
    rows, key = [], jax.random.key(args.seed)
    for name in args.strategies.split(","):
        for label, (compiled, call, updates) in programs_of(
                name, args.evals, args.runs, args.dim, key, args.unroll).items():
            hlo = compiled.as_text()
            if args.dump:
                os.makedirs(args.dump, exist_ok=True)
                with open(os.path.join(args.dump, label.replace(" ", "_") + ".hlo.txt"), "w") as f:
                    f.write(hlo)
            st = static_count(hlo)
            row = {"program": label, "updates": updates,
                   "static_per_update": st["kernels"] / updates,
                   "unknown_trip_loops": st["unknown_trip_loops"]}
            if args.trace:
                total_updates = args.evals // common.strategy(name, args.dim).population_size
                tr = traced(call, total_updates)
                if tr is not None:
                    row.update(trace_per_update=tr["kernels_per_update"],
                               busy_us_per_update=tr["busy_us_per_update"], trace=tr["kernels"],
                               timeline=tr["timeline"])
            rows.append(row)
            traced_text = (f", {row['trace_per_update']:.2f} traced, "
                           f"{row['busy_us_per_update']:.2f} µs busy"
                           if "trace_per_update" in row else "")
            print(f"== {label}: {row['static_per_update']:.2f} kernels per update (static)"
                  + traced_text, flush=True)
            for k, (n, us) in list(row.get("trace", {}).items())[:30]:
                print(f"   {n:6.2f}/update {us:7.2f} us  {k}")
            if "timeline" in row:
                t = row["timeline"]
                print(f"   device span {t['span_us']:.0f} us, idle {t['idle_us']:.0f} us "
                      f"({t['gaps_over_10us']} gaps > 10 us: {t['gaps_over_10us_total_us']:.0f} us)")
                for k, (n, us) in list(t["host"].items())[:12]:
                    print(f"   host {n:6d} x {us:9.1f} us  {k[:70]}")
    path = common.write_json("kernels_per_update", {
        "config": {"evals": args.evals, "runs": args.runs, "dim": args.dim,
                   "unroll": args.unroll}, "rows": rows},
        args.out)
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
