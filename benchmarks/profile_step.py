"""Where one update of PGPE and SyS-MPGPE spends its time at the paper's protocol.

Protocol: 200-D Rastrigin, 100 runs vmapped, one symmetric pair per update. Each piece of
an update is timed in isolation, the way it runs inside the real loop: jit-compiled,
vmapped over the 100 runs, inside a ``lax.scan`` of ``--updates`` iterations, so that the
per-iteration cost is measured and not the dispatch of one call. Each piece's inputs vary
from iteration to iteration (they are fed as the scan's ``xs``, or come from the carry), so
XLA cannot hoist the piece out of the loop, and its outputs are folded into the carry (a
sum), so it cannot be removed as dead code.

The harness itself (the scan, slicing the xs, the fold) is timed as an empty piece and
subtracted: "net µs/update" = piece − harness. Each piece's time still includes perturbing
the state it reads (one add over each (K, n) leaf) and summing its output, so the pieces
add up to somewhat more than the full step. Repeats of all pieces are interleaved and
medians reported. The pieces:

  key split          one ``jax.random.split`` (an update does two: the loop's, and the one
                     inside ``ask`` into a component key and a noise key)
  component choice   ``distributions.choose_components`` (inverse CDF, one uniform per
                     parameter and pair)
  normal noise       ``jax.random.normal`` of shape (pairs, n)
  ask (full)         ``strategy.ask``: its key split, component choice, noise, and the
                     gather (μ and σ of the chosen components, ε = z·σ, population μ ± ε)
  fitness            Rastrigin of the (2, n) population
  tell: gradient     reward factors and the per-pair (P, n) contributions of the chosen
                     components (all the default fused tell needs before writing them)
  tell: dense scatter+apply  those contributions averaged into (K, n) arrays by (P, K, n)
                     masks, then :func:`jpgpe.updates.dense_update` (the α-scaled step,
                     the floors, π renormalised, the finiteness guard: the path of
                     several pairs with K > 1)
  tell: floors       :func:`jpgpe.updates.floor` alone (σ and π floors, part of "apply")
  tell: full         ``strategy.tell`` (non-finite policy, baseline, gradient, and with the
                     default plain step :func:`jpgpe.updates.fused_update`, the write of
                     the chosen entries)
  full step          split + ask + fitness + tell: the bare compiled step loop's update
                     (:func:`jpgpe.loop.steps.bare_loop`)

It also counts the HLO instructions of the full step's loop body that do work (fusions,
loops, custom calls, ...; on a GPU each is roughly one kernel launch) and times the noise
piece with the three PRNG implementations of JAX.

    python -m benchmarks.profile_step [--quick] [--updates U] [--out PATH]
"""
from __future__ import annotations

import re

from experiments import paper
from tools import reporting

from benchmarks import common

NUM_PARAMS = paper.FIGURES["fig2"].num_params
NUM_RUNS = paper.FIGURES["fig2"].runs


def make_pieces(s, fitness_fn, updates, runs, key):
    """``{name: (fn, args)}``: each fn a vmapped scan over ``updates`` iterations of a piece."""
    import jax
    import jax.numpy as jnp

    from jpgpe import distributions as dist
    from jpgpe import updates

    n, P = s.num_params, s.num_pairs
    states, keys = common.init_states(s, key, runs)
    # a realistic mid-run state: run the real loop for a while
    states = jax.jit(common.bare_runs(s, fitness_fn, 50))(states, keys)
    keys = jax.vmap(jax.random.fold_in, in_axes=(0, None))(keys, 1)

    kx = jax.random.split(jax.random.fold_in(key, 1), 6)
    step_keys = jax.vmap(lambda k: jax.random.split(k, updates))(keys)          # (R, U)
    zeros = jnp.zeros((runs, updates))                                         # (R, U)
    rewards = jax.random.uniform(kx[3], (runs, updates, 2 * P), minval=2000.0, maxval=4000.0)

    def fold(acc, out):
        return acc + sum(jnp.sum(x).astype(acc.dtype) for x in jax.tree.leaves(out))

    def perturb(state, z):
        """The state as the piece sees it this iteration (z = 0 at run time, unknown to XLA)."""
        mix = state.mixture
        return state._replace(mixture=mix._replace(means=mix.means + z, stds=mix.stds + z))

    def scan_piece(piece):
        """piece(state, x) -> output to fold; run over xs, state fixed (perturbed)."""
        def one_run(state, xs):
            def body(acc, x):
                z, rest = x[0], x[1:]
                return fold(acc, piece(perturb(state, z), *rest)), None
            return jax.lax.scan(body, jnp.zeros((), jnp.float32), xs)[0]
        return jax.vmap(one_run)

    def scan_state_piece(piece):
        """piece(state, x) -> new state, carried (the tell pieces)."""
        def one_run(state, xs):
            def body(state, x):
                return piece(state, *x), None
            return jax.lax.scan(body, state, xs)[0]
        return jax.vmap(one_run)

    kd = lambda k: jax.random.key_data(k).astype(jnp.float32)
    # real ask outputs, one per iteration, made outside the timed loop (for the tell pieces)
    asks = jax.jit(jax.vmap(jax.vmap(s.ask, in_axes=(0, None))))(step_keys, states)
    ask_pops, ask_states = asks
    hp_of = lambda st: st.hyperparams

    def gradient(state, ask, r):
        """Per-pair contributions (P, n) of the chosen components (the sparse tell's input)."""
        return s._pair_gradients(ask, r, state.baseline, jnp.max(r) + 1.0, hp_of(state))

    def dense_apply(state, ask, r):
        """The same averaged into (K, n) arrays, applied by the dense path."""
        mask = dist.component_mask(ask.components, s.num_components)
        grads = s._average_into_components(mask, gradient(state, ask, r))
        mixture = updates.dense_update(state.mixture, grads, s._step_sizes(hp_of(state)),
                                       jnp.bool_(True))
        return state._replace(mixture=mixture)

    pieces = {
        "harness": (scan_piece(lambda st: jnp.zeros(())), (states, (zeros,))),
        "key split": (scan_piece(lambda st, k: kd(jax.random.split(k))),
                      (states, (zeros, step_keys))),
        "component choice": (scan_piece(lambda st, k: dist.choose_components(k, st.mixture, P)),
                             (states, (zeros, step_keys))),
        "normal noise": (scan_piece(lambda st, k: jax.random.normal(k, (P, n))),
                         (states, (zeros, step_keys))),
        "ask (full)": (scan_piece(lambda st, k: s.ask(k, st)), (states, (zeros, step_keys))),
        "fitness": (scan_piece(lambda st, x: fitness_fn(x)), (states, (zeros, ask_pops))),
        "tell: gradient": (scan_piece(gradient), (states, (zeros, ask_states, rewards))),
        "tell: dense scatter+apply": (scan_state_piece(dense_apply),
                                      (states, (ask_states, rewards))),
        "tell: floors": (scan_state_piece(lambda st, r: st._replace(mixture=dist.Mixture(
            **updates.floor({**updates.as_groups(st.mixture),
                             "means": st.mixture.means + 1e-6 * r.mean()})))),
            (states, (rewards,))),
        "tell: full": (scan_state_piece(lambda st, a, r: s.tell(st, a, r)),
                       (states, (ask_states, rewards))),
        "full step": (common.bare_runs(s, fitness_fn, updates), (states, keys)),
    }
    return pieces


def count_body_ops(compiled_text: str) -> dict:
    """Count working instructions in the outermost while loop's body (≈ kernels per update)."""
    m = re.search(r"while\(.*?body=%?([\w.\-]+)", compiled_text.split("ENTRY", 1)[-1])
    if not m:
        return {}
    comps = {}
    for block in re.finditer(r"^%?([\w.\-]+) \(.*?\{\n(.*?)\n\}", compiled_text, re.S | re.M):
        comps[block.group(1)] = block.group(2)
    skip = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast", "copy-start",
            "copy-done", "partition-id", "replica-id"}
    counts: dict[str, int] = {}

    def walk(name, depth=0):
        body = comps.get(name, "")
        for line in body.splitlines():
            mm = re.match(r"\s*(?:ROOT )?%?[\w.\-]+ = \S+(?: \S+)*? ([a-z\-]+)\(", line)
            if not mm:
                continue
            op = mm.group(1)
            if op in skip:
                continue
            counts[op] = counts.get(op, 0) + 1
            if op == "while" and depth < 3:
                inner = re.search(r"body=%?([\w.\-]+)", line)
                trips = re.search(r'"n":"(\d+)"', line)
                if inner:
                    before = dict(counts)
                    walk(inner.group(1), depth + 1)
                    k = int(trips.group(1)) if trips else 1
                    for o in counts:  # an inner loop runs its body k times
                        counts[o] = before.get(o, 0) + (counts[o] - before.get(o, 0)) * k
    walk(m.group(1))
    return {"total": sum(counts.values()), "by_op": dict(sorted(counts.items(), key=lambda x: -x[1]))}


def rng_impls(updates, runs, n, repeats):
    """µs/update of split + normal(1, n) under each PRNG implementation."""
    import jax

    def make(impl):
        def body(c, _):
            key, acc = c
            key, k = jax.random.split(key)
            return (key, acc + jax.random.normal(k, (1, n)).sum()), None

        def run(keys):
            return jax.vmap(lambda k: jax.lax.scan(body, (k, 0.0), None, length=updates)[0][1])(keys)

        keys = jax.random.split(jax.random.key(0, impl=impl), runs)
        return common.compile_jit(run, keys)[0], keys

    calls = {}
    for impl in ("threefry2x32", "rbg", "unsafe_rbg"):
        f, k = make(impl)
        calls[impl] = (lambda f=f, k=k: f(k))
    timed = common.interleaved(calls, repeats)
    return {impl: 1e6 * st["median_s"] / updates for impl, st in timed.items()}


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--updates", type=int, default=None, help="scan length (default 500; --quick 50)")
    p.add_argument("--runs", type=int, default=NUM_RUNS)
    p.add_argument("--dim", type=int, default=NUM_PARAMS)
    args = p.parse_args(argv)
    updates = args.updates or (50 if args.quick else 500)
    repeats = args.repeats or (3 if args.quick else 7)

    import jax

    from jpgpe.tasks.rastrigin import rastrigin

    n, runs = args.dim, args.runs
    key = jax.random.key(args.seed)
    strategies = {name: common.strategy(name, n) for name in ("PGPE", "SysMPGPE")}
    print(f"# step profile: {n}-D Rastrigin, {runs} vmapped runs, one pair per update, "
          f"scan of {updates} updates, {repeats} interleaved repeats (median)")
    print("#", common.describe_machine(), flush=True)
    calls, meta = {}, {}
    for sname, s in strategies.items():
        for pname, (fn, a) in make_pieces(s, rastrigin, updates, runs, key).items():
            try:
                compiled, c = common.compile_jit(fn, *a)
            except Exception as e:  # noqa: BLE001 - a private method renamed: report, go on
                print(f"  {sname} / {pname}: not measured ({type(e).__name__}: {e})")
                continue
            calls[(sname, pname)] = (lambda f=compiled, a=a: f(*a))
            meta[(sname, pname)] = {"compile_s": c}
            if pname == "full step":
                meta[(sname, pname)]["hlo_body_ops"] = count_body_ops(compiled.as_text())
    timed = common.interleaved({f"{a}|{b}": f for (a, b), f in calls.items()}, repeats)
    rows = []
    for sname in strategies:
        harness = timed[f"{sname}|harness"]["median_s"]
        full = timed.get(f"{sname}|full step", {}).get("median_s")
        for (a, pname) in calls:
            if a != sname:
                continue
            st = timed[f"{a}|{pname}"]
            raw = 1e6 * st["median_s"] / updates
            net = raw if pname in ("harness", "full step") else raw - 1e6 * harness / updates
            rows.append({"strategy": sname, "piece": pname, "us_per_update": raw,
                         "net_us_per_update": net,
                         "share_of_full_step": (net * updates / 1e6 / full) if full else None,
                         "iqr_us": 1e6 * st["iqr_s"] / updates, **meta[(a, pname)],
                         "all_s": st["all_s"]})
    reporting.print_table(rows, ["strategy", "piece", "us_per_update", "net_us_per_update",
                                 "share_of_full_step", "iqr_us", "compile_s"],
                          title="µs per update for all runs (net = minus the harness where it applies)",
                          align="right")
    for sname in strategies:
        ops = meta.get((sname, "full step"), {}).get("hlo_body_ops")
        if ops:
            print(f"{sname}: {ops['total']} working HLO instructions per update "
                  f"(inner loops unrolled by their trip count): {ops['by_op']}")
    rng = rng_impls(updates, runs, n, repeats)
    print("split + normal((1, n)) per update by PRNG implementation (µs):",
          {k: round(v, 1) for k, v in rng.items()})
    path = common.write_json("profile_step", {
        "config": {"num_params": n, "num_runs": runs, "pairs": 1, "updates_per_call": updates,
                   "repeats": repeats, "quick": args.quick,
                   "strategies": {k: repr(v) for k, v in strategies.items()}},
        "rows": rows, "prng_impls_us_per_update": rng}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
