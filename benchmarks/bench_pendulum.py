"""Pendulum rollout throughput: MJX vs the analytic JAX twin, at a few batch sizes, with a
byte model of one time step (docs/PERFORMANCE.md).

Histories/s = rollouts (episodes) per second; steps/s = histories/s x steps per episode.
Compile time (lower + compile) is measured separately from the steady-state run time, which
is the median of ``--reps`` timed calls (each blocked until ready). Variants of one batch
size (``--unroll`` values, and ``--mjx-jacobian`` values for MJX) are compiled first and then
timed interleaved (A, B, A, B, ...), so their ratios are measured side by side.

Every row also carries a ``model`` entry, read from the compiled program itself
(``compiled.as_text()`` of this backend) and from the task:

* ``kernels_per_step``: top-level HLO ops per time step inside the time loop's body
  (fusions, dots, custom calls, copies, ...; ``loop_body_ops`` has the histogram), i.e.
  kernel launches per step on a GPU;
* ``loop_carry_bytes_per_rollout``: bytes of the while loop's per-rollout carry after XLA's
  simplification (state + return + policy weights + hoisted per-rollout invariants);
* ``hlo_bytes_per_step``: bytes per rollout per step if every top-level op of the loop body
  reads its operands from and writes its results to memory (sum of operand + result sizes /
  batch / unroll): the traffic of the program as XLA compiled it on this backend;
* ``min_bytes_per_step``: the least a step must move if the state round-trips through memory:
  analytic twin: read qpos, qvel, return and the 3 weights, write qpos, qvel, return =
  36 B in float32 (24 B if the weights stay on chip); MJX: the same 36 B, and
  ``data_roundtrip_bytes_per_step`` = 2 x (``data_bytes_per_world`` + return) + weights if
  the whole ``mjx.Data`` went through memory;
* ``achieved_GB_per_s``: steps/s x each byte count, and ``fraction_of_copy_bw`` against the
  copy bandwidth measured in the same process (``y = x + 1`` on a large float32 array,
  read + write bytes / time; skip with ``--no-copy-bw``);
* ``xla_cost_analysis``: XLA's own flops / transcendentals / bytes estimate (raw; XLA counts
  a while body once, not per iteration, on the CPU).

    python -m benchmarks.bench_pendulum                 # full table, writes results/pendulum_bench/
    python -m benchmarks.bench_pendulum --quick         # seconds
    python -m benchmarks.bench_pendulum --unroll 1,4,16 --mjx-jacobian sparse,dense --dump-hlo
"""
from __future__ import annotations

import argparse
import collections
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from tools import reporting

_DTYPE_BYTES = {"f64": 8, "f32": 4, "f16": 2, "bf16": 2, "s64": 8, "u64": 8, "s32": 4, "u32": 4,
                "s16": 2, "u16": 2, "s8": 1, "u8": 1, "pred": 1, "c64": 8, "c128": 16}
_FREE_OPS = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast"}


def _type_bytes(type_str: str) -> int:
    """Bytes of an HLO type string such as ``f32[1024,3]{1,0}`` or a tuple of them."""
    total = 0
    for dt, dims in re.findall(r"\b([a-z]+\d*)\[([\d,]*)\]", type_str):
        if dt in _DTYPE_BYTES:
            n = 1
            for d in filter(None, dims.split(",")):
                n *= int(d)
            total += n * _DTYPE_BYTES[dt]
    return total


def _computations(text: str) -> dict:
    """HLO module text -> {computation name: [instruction lines]}."""
    comps, cur = {}, None
    for line in text.splitlines():
        m = re.match(r"^(?:ENTRY )?%(\S+) .*\{\s*$", line)
        if m:
            cur = m.group(1)
            comps[cur] = []
        elif line.startswith("}"):
            cur = None
        elif cur is not None and "=" in line:
            comps[cur].append(line.strip())
    return comps


_INSTR = re.compile(r"^(?:ROOT )?%(\S+) = (.+?) ([\w-]+)\((.*)$")


def _parse(line: str):
    """(name, type string, opcode, operand names, rest) of one HLO instruction line."""
    m = _INSTR.match(line)
    if not m:
        return None
    name, type_str, op, rest = m.groups()
    # operands: the %names inside the op's argument list (up to its closing parenthesis)
    depth, end = 1, len(rest)
    for i, ch in enumerate(rest):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0:
            end = i
            break
    operands = re.findall(r"%([\w.\-]+)", rest[:end])
    return name, type_str, op, operands, rest[end:]


#: MuJoCo pipeline stages (MJX function names) and this task's own code, for the breakdown
_TOP_STAGES = ("fwd_position", "fwd_velocity", "fwd_actuation", "fwd_acceleration", "euler")
_STAGES = ("kinematics", "com_pos", "camlight", "tendon", "crb", "tendon_armature", "factor_m",
           "collision", "make_constraint", "transmission", "com_vel", "passive", "rne",
           "tendon_bias", "solve_m", "xfrc_accumulate", "_advance", "_integrate_pos",
           "paper_controller", "distance_from_upright", "wrap_angle")


def _frame_functions(text: str) -> dict:
    """stack_frame_id -> function names from innermost to outermost (HLO metadata tables)."""
    section, funcs, locs, parents = None, {}, {}, {}
    for line in text.splitlines():
        if line in ("FileNames", "FunctionNames", "FileLocations", "StackFrames"):
            section = line
            continue
        if not line.strip() or line.startswith(("%", "ENTRY", "HloModule")):
            if line.startswith(("%", "ENTRY")):
                section = None
            continue
        m = re.match(r"^(\d+) (.*)$", line)
        if not m or section is None:
            continue
        i, rest = int(m.group(1)), m.group(2)
        if section == "FunctionNames":
            funcs[i] = rest.strip('"').split(".")[-1]
        elif section == "FileLocations":
            f = re.search(r"function_name_id=(\d+)", rest)
            locs[i] = int(f.group(1)) if f else None
        elif section == "StackFrames":
            f = re.search(r"file_location_id=(\d+) parent_frame_id=(\d+)", rest)
            if f:  # the printed parent id is the parent's id + 1 (1 = no parent)
                parents[i] = (int(f.group(1)), int(f.group(2)) - 1)
    chains = {}
    for fid in parents:
        chain, k, seen = [], fid, set()
        while k in parents and k not in seen:
            seen.add(k)
            loc, k = parents[k]
            chain.append(funcs.get(locs.get(loc), "?"))
        chains[fid] = chain
    return chains


def _stage(line: str, chains: dict) -> str:
    """Pipeline stage of one instruction: 'top>inner' from its source stack (or op_name)."""
    m = re.search(r"stack_frame_id=(\d+)", line)
    chain = chains.get(int(m.group(1)), []) if m else []
    if not chain:  # no stack frames: fall back on the named scopes in op_name
        op = re.search(r'op_name="([^"]*)"', line)
        chain = list(reversed(op.group(1).split("/"))) if op else []
    inner = next((f for f in chain if f in _STAGES), None)
    top = next((f for f in chain if f in _TOP_STAGES), None)
    if top is None and inner is None:
        if "body" in chain or "step" in chain:
            return "episode (policy, reward; the twin's step)"
        return "unattributed (e.g. dots without metadata)" if "dot" in line else "unattributed"
    return f"{top}>{inner}" if top and inner else (top or inner)


def hlo_loop_stats(text: str, batch: int, steps_per_iteration: int) -> dict:
    """Ops, kernels and bytes per time step of the largest while loop of an HLO module.

    Top-level ops of the loop body (following plain ``call``s, e.g. command buffers, into
    their computations) count as kernels; parameter/constant/tuple plumbing is free. Bytes
    per op = operand bytes + result bytes; totals are divided by ``batch`` and by the scan's
    ``steps_per_iteration`` (its unroll).
    """
    comps = _computations(text)
    loops = []
    for lines in comps.values():
        for line in lines:
            p = _parse(line)
            if p and p[2] == "while":
                body = re.search(r"body=%([\w.\-]+)", p[4])
                loops.append((_type_bytes(p[1]), p[1], body.group(1) if body else None))
    if not loops:
        return {"while_loops": 0}
    carry_bytes, carry_type, body = max(loops)
    ops = collections.Counter()
    stage_kernels, stage_bytes = collections.Counter(), collections.Counter()
    chains = _frame_functions(text)
    moved = 0

    def walk(comp: str, depth: int = 0):
        nonlocal moved
        shapes = {}
        for line in comps.get(comp, []):
            p = _parse(line)
            if not p:
                continue
            name, type_str, op, operands, rest = p
            shapes[name] = type_str
            if op in _FREE_OPS:
                continue
            called = re.search(r"to_apply=%([\w.\-]+)", rest) or re.search(
                r"calls=%([\w.\-]+)", rest)
            if op == "call" and called and depth < 4:
                walk(called.group(1), depth + 1)
                continue
            ops[op] += 1
            nbytes = _type_bytes(type_str) + sum(_type_bytes(shapes.get(o, "")) for o in operands)
            moved += nbytes
            st = _stage(line, chains)
            stage_kernels[st] += 1
            stage_bytes[st] += nbytes

    walk(body)
    # per-rollout carry: tuple elements with the batch among their dimensions
    elems = re.findall(r"\b[a-z]+\d*\[([\d,]*)\]", carry_type)
    types = re.findall(r"\b([a-z]+\d*\[[\d,]*\])", carry_type)
    per_rollout = sum(_type_bytes(t) for t, dims in zip(types, elems)
                      if str(batch) in dims.split(",")) if batch > 1 else None
    k = max(1, int(steps_per_iteration))
    return {
        "while_loops": len(loops),
        "loop_body_ops": dict(ops.most_common()),
        "kernels_per_iteration": int(sum(ops.values())),
        "kernels_per_step": sum(ops.values()) / k,
        "loop_carry_bytes": int(carry_bytes),
        "loop_carry_bytes_per_rollout": None if per_rollout is None else per_rollout / batch,
        "hlo_bytes_per_step": moved / batch / k,
        "by_stage": {st: {"kernels_per_step": n / k,
                          "hlo_bytes_per_step": stage_bytes[st] / batch / k}
                     for st, n in stage_kernels.most_common()},
    }


def data_bytes_per_world(task) -> dict:
    """Sum of leaf nbytes of one world's ``mjx.Data`` (this task's dtype), by dtype."""
    import jax

    leaves = jax.tree_util.tree_leaves(task.env.reset(None).data)
    by = collections.Counter()
    for x in leaves:
        by[str(x.dtype)] += int(x.nbytes)
    return {"total": int(sum(by.values())), "leaves": len(leaves), "by_dtype": dict(by)}


def copy_bandwidth(elements: int, repeats: int = 3) -> dict:
    """Read + write bytes/s of ``y = x + 1`` on a float32 array (bench_large_batch's)."""
    from benchmarks.bench_large_batch import copy_bandwidth as measure

    return measure(repeats, elements)


def _model(stats: dict, steps_per_s: float, dtype_bytes: int, copy_gbs, data_bytes):
    """Byte model numbers of one row (per rollout per time step)."""
    state = 3 * dtype_bytes  # qpos, qvel, return accumulator
    weights = 3 * dtype_bytes
    counts = {"min_bytes_per_step": 2 * state + weights,
              "min_bytes_per_step_weights_on_chip": 2 * state}
    if stats.get("hlo_bytes_per_step") is not None:
        counts["hlo_bytes_per_step"] = stats["hlo_bytes_per_step"]
    if data_bytes is not None:
        counts["data_roundtrip_bytes_per_step"] = 2 * (data_bytes + dtype_bytes) + weights
    model = {"dtype_bytes": dtype_bytes, **stats, **counts}
    model["achieved_GB_per_s"] = {k: v * steps_per_s / 1e9 for k, v in counts.items()}
    if copy_gbs:
        model["copy_GB_per_s"] = copy_gbs
        model["fraction_of_copy_bw"] = {k: v / copy_gbs
                                        for k, v in model["achieved_GB_per_s"].items()}
    if data_bytes is not None:
        model["data_bytes_per_world"] = data_bytes
    return model


def compile_one(simulator, batch, steps, dtype, seed, unroll, jacobian):
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import Pendulum

    kw = {"jacobian": jacobian} if simulator == "mjx" else {}
    task = Pendulum(simulator=simulator, num_steps=steps, dtype=dtype, scan_unroll=unroll, **kw)
    w = jnp.asarray(np.random.default_rng(seed).uniform(-20, 20, (batch, 3)), dtype)
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(task.rollout).lower(w).compile()
    compile_s = time.perf_counter() - t0
    return task, w, compiled, compile_s


def bench_group(simulator, batch, steps, reps, dtype, seed, unrolls, jacobians, copy_gbs,
                dump_dir=None):
    """Rows for one (simulator, batch): every (jacobian, unroll) variant, timed interleaved."""
    import jax
    import jax.numpy as jnp

    from jpgpe.platforms import scan_unroll_for

    variants = []
    for jac in (jacobians if simulator == "mjx" else [None]):
        for u in unrolls:
            task, w, compiled, compile_s = compile_one(simulator, batch, steps, dtype, seed, u,
                                                       jac)
            t0 = time.perf_counter()
            first = np.asarray(jax.block_until_ready(compiled(w)))  # warm-up
            first_s = time.perf_counter() - t0
            resolved = (scan_unroll_for(simulator, batch, jax.default_backend())
                        if u == "auto" else u)
            variants.append({"task": task, "w": w, "compiled": compiled, "jacobian": jac,
                             "unroll": u, "unroll_resolved": resolved,
                             "compile_s": compile_s, "first_run_s": first_s,
                             "first": first, "times": []})
    for _ in range(reps):
        for v in variants:
            t0 = time.perf_counter()
            jax.block_until_ready(v["compiled"](v["w"]))
            v["times"].append(time.perf_counter() - t0)
    ref = variants[0]["first"]
    dtype_bytes = jnp.dtype(dtype).itemsize
    rows = []
    for v in variants:
        data_bytes = data_bytes_per_world(v["task"])["total"] if simulator == "mjx" else None
        med = float(np.median(v["times"]))
        text = v["compiled"].as_text()
        stats = hlo_loop_stats(text, batch, v["unroll_resolved"])
        if dump_dir is not None:
            jac = f"_{v['jacobian']}" if v["jacobian"] else ""
            (dump_dir / f"{simulator}{jac}_u{v['unroll']}_b{batch}.hlo.txt").write_text(text)
        try:
            ca = v["compiled"].cost_analysis()
            ca = ca[0] if isinstance(ca, (list, tuple)) else ca
            cost = {k: float(ca[k]) for k in ("flops", "transcendentals", "bytes accessed")
                    if k in ca}
        except Exception:  # noqa: BLE001 - not every backend offers it
            cost = None
        sps = batch * steps / med
        model = _model(stats, sps, dtype_bytes, copy_gbs, data_bytes)
        model["xla_cost_analysis"] = cost
        rows.append({"simulator": simulator, "batch": batch, "steps": steps,
                     "dtype": jnp.dtype(dtype).name, "unroll": v["unroll"],
                     "unroll_resolved": v["unroll_resolved"],
                     "jacobian": v["jacobian"], "compile_s": round(v["compile_s"], 3),
                     "first_run_s": round(v["first_run_s"], 5),
                     "run_s_median": med, "run_s_all": [round(t, 5) for t in v["times"]],
                     "histories_per_s": batch / med, "steps_per_s": sps,
                     "us_per_step": med / steps * 1e6,
                     "same_returns_as_first_variant": bool(np.array_equal(v["first"], ref)),
                     "model": model})
    return rows


def _ints(text):
    return [int(b) for b in text.split(",") if b.strip()]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiny sizes (seconds)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default results/pendulum_bench/)")
    p.add_argument("--steps", type=int, default=None, help="steps per episode (2000)")
    p.add_argument("--reps", type=int, default=None, help="timed repetitions (5)")
    p.add_argument("--mjx-batches", default=None, help="comma list (1,64,1024,4096)")
    p.add_argument("--analytic-batches", default=None, help="comma list (1,64,1024,4096,16384)")
    p.add_argument("--unroll", default="1",
                   help="comma list of lax.scan unroll values to compare: positive ints or"
                        " auto (the task's default, resolved per platform and batch; default 1)")
    p.add_argument("--mjx-jacobian", default="auto",
                   help="comma list of MJX jacobian options to compare: auto (the task's "
                        "default, = dense here), sparse, dense (default auto)")
    p.add_argument("--simulators", default="analytic,mjx", help="comma list (analytic,mjx)")
    p.add_argument("--no-copy-bw", action="store_true",
                   help="do not measure the copy bandwidth (fraction_of_copy_bw is then absent)")
    p.add_argument("--copy-elements", type=int, default=None,
                   help="float32 elements of the copy-bandwidth array (2^26; --quick 2^22)")
    p.add_argument("--dump-hlo", action="store_true",
                   help="write the compiled programs' HLO text (largest batch of each "
                        "simulator, every variant) to OUT/hlo/")
    p.add_argument("--float64", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    quick = args.quick
    steps = args.steps or (100 if quick else 2000)
    reps = args.reps or (2 if quick else 5)
    mjx_b = _ints(args.mjx_batches or ("1,64" if quick else "1,64,1024,4096"))
    an_b = _ints(args.analytic_batches or ("1,64" if quick else "1,64,1024,4096,16384"))
    unrolls = [u.strip() for u in args.unroll.split(",") if u.strip()]
    jacobians = [j.strip() for j in args.mjx_jacobian.split(",") if j.strip()]
    sims = [s.strip() for s in args.simulators.split(",") if s.strip()]
    if not unrolls or not all(u == "auto" or (u.isdigit() and int(u) >= 1) for u in unrolls):
        p.error(f"--unroll needs positive integers or auto, got {args.unroll!r}")
    unrolls = [u if u == "auto" else int(u) for u in unrolls]
    bad = set(jacobians) - {"sparse", "dense", "auto"} or set(sims) - {"analytic", "mjx"}
    if bad or not jacobians:
        p.error(f"unknown --mjx-jacobian / --simulators value(s): {sorted(bad)}")
    out = args.out or reporting.RESULTS_ROOT / ("_scratch/pendulum_bench" if quick else "pendulum_bench")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dump_dir = None
    if args.dump_hlo:
        dump_dir = out / "hlo"
        dump_dir.mkdir(exist_ok=True)
    args.experiment = "bench_pendulum"
    args.module = __spec__.name
    args.argv = list(sys.argv[1:] if argv is None else argv)

    import jax
    import jax.numpy as jnp
    import mujoco

    if args.float64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if args.float64 else jnp.float32
    copy = None
    if not args.no_copy_bw:
        copy = copy_bandwidth(args.copy_elements or (1 << 22 if quick else 1 << 26))
        if not args.no_progress:
            print(f"[bench_pendulum] copy bandwidth (y = x + 1, read + write): "
                  f"{copy['GB_per_s']:.1f} GB/s", flush=True)
    copy_gbs = copy["GB_per_s"] if copy else None
    rows = []
    for sim, batches in (("analytic", an_b), ("mjx", mjx_b)):
        if sim not in sims:
            continue
        for b in batches:
            if not args.no_progress:
                print(f"[bench_pendulum] {sim} batch={b} steps={steps} unroll={unrolls}"
                      + (f" jacobian={jacobians}" if sim == "mjx" else ""), flush=True)
            rows.extend(bench_group(sim, b, steps, reps, dtype, args.seed, unrolls, jacobians,
                                    copy_gbs, dump_dir if b == max(batches) else None))
    table = []
    for r in rows:
        m = r["model"]
        t = {k: r[k] for k in ("simulator", "batch", "unroll", "jacobian", "compile_s",
                               "run_s_median", "us_per_step", "steps_per_s")}
        t["kernels/step"] = m.get("kernels_per_step")
        t["B/step hlo"] = m.get("hlo_bytes_per_step")
        t["GB/s hlo"] = m["achieved_GB_per_s"].get("hlo_bytes_per_step")
        t["GB/s min36"] = m["achieved_GB_per_s"]["min_bytes_per_step"]
        table.append(t)
    reporting.print_table(table, title="pendulum rollout throughput (median of reps) and byte model")

    # the machine may be shared: record how busy it was (1-, 5-, 15-minute load averages)
    meta = reporting.metadata(args, mujoco=mujoco.__version__, dtype=jnp.dtype(dtype).name,
                              load_average=list(os.getloadavg()))
    reporting.write_json(out / "bench.json", {"rows": rows, "copy_bandwidth": copy, "meta": meta},
                         allow_nan=True)
    return {"rows": rows, "out": str(out), "copy_bandwidth": copy}


if __name__ == "__main__":
    main()
