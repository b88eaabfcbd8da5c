"""Micro-benchmarks behind the decisions in docs/PERFORMANCE.md (paper-protocol sizes).

Each experiment times a few variants of one piece of an update, side by side, in a
jit-compiled ``lax.scan`` vmapped over 100 runs of n = 200 (``accumulate``: one run of
10⁴ pairs, n = 2000 on a GPU, n = 200 on a CPU; 10³ and 200 with --quick), with
interleaved repeats:

    python -m benchmarks.microbench rng       # threefry bits/uniform/normal, 1, 4 or 16 updates per call
    python -m benchmarks.microbench choice    # inverse-CDF component choice: jpgpe's cumsum,
                                              # running sum, associative scan
    python -m benchmarks.microbench cos       # Rastrigin with jnp.cos vs jpgpe's polynomial cos(2πx)
    python -m benchmarks.microbench write     # SyS-MPGPE step: gather by take_along_axis or one-hot,
                                              # write by masked select (jpgpe's) or scatter
    python -m benchmarks.microbench accumulate  # many pairs, K > 1: per-component sums of (P, n)
                                              # contributions (one-hot, sibling sums, scatter-add, einsum)
    python -m benchmarks.microbench prune     # SyS-MPGPE step with the transform prune(0.0) chained
                                              # (the pruning step compiled in) vs none
    python -m benchmarks.microbench sampler   # a mixture draw: two random words (jpgpe's) or one
                                              # word for both component and noise
    python -m benchmarks.microbench all

Where a variant is jpgpe's own formulation it calls jpgpe (``choose_components``, the
strategy's ``ask`` and ``tell``, :mod:`jpgpe.updates`); only the alternatives are written
here.

It prints µs per update (median and IQR) and writes JSON like every benchmark here.
"""
from __future__ import annotations

import contextlib
import functools

from experiments import paper
from tools import reporting

from benchmarks import common

RUNS, N, K = paper.FIGURES["fig2"].runs, paper.FIGURES["fig2"].num_params, paper.NUM_COMPONENTS


def _scan(piece, updates):
    """A vmapped scan whose body draws a fresh key, calls ``piece(key, carry)`` and folds it in."""
    import jax
    import jax.numpy as jnp

    def one_run(key, carry):
        def body(c, _):
            acc, key, carry = c
            key, k = jax.random.split(key)
            out, carry = piece(k, carry)
            return (acc + jnp.sum(out).astype(jnp.float32), key, carry), None

        return jax.lax.scan(body, (jnp.zeros(()), key, carry), None, length=updates)[0]

    return jax.jit(jax.vmap(one_run))


def rng_variants(updates):
    import jax
    import jax.numpy as jnp

    draw = {"bits": lambda k, s: jax.random.bits(k, s).astype(jnp.float32),
            "uniform": jax.random.uniform, "normal": jax.random.normal}
    out = {}
    for name, fn in draw.items():
        for batch in (1, 4, 16):  # numbers for `batch` updates drawn in one call
            piece = lambda k, c, fn=fn, b=batch: (fn(k, (b, 2, N)), c)
            out[f"{name}, {batch} per call"] = _scan(piece, updates // batch)
    return out


def choice_variants(updates):
    import jax
    import jax.numpy as jnp

    from jpgpe import distributions as dist

    def running(w, u):
        x, acc, c = u * w.sum(0), jnp.zeros_like(u), jnp.zeros(u.shape, jnp.int32)
        for k in range(K - 1):
            acc = acc + w[k]
            c = c + (x >= acc)
        return c

    def assoc(w, u):
        cdf = jax.lax.associative_scan(jnp.add, w, axis=0)
        return (u[:, None, :] * cdf[-1] >= cdf).sum(axis=1).clip(max=K - 1)

    def piece_of(choose):
        def piece(k, w):
            return choose(w, jax.random.uniform(k, (1, N))), w
        return piece

    def jpgpe_choice(k, w):  # the same uniform draw, then jpgpe's inverse CDF (a cumsum)
        return dist.choose_components(k, dist.Mixture(w, w, w), 1), w

    variants = {"uniform only": piece_of(lambda w, u: u), "cumsum": jpgpe_choice,
                "running sum": piece_of(running), "associative scan": piece_of(assoc)}
    return {name: _scan(piece, updates) for name, piece in variants.items()}


def cos_variants(updates):
    import jax

    from jpgpe.tasks import rastrigin as ras

    def piece_of(f):
        def piece(k, c):
            return f(jax.random.uniform(k, (2, N), minval=-6.0, maxval=6.0)), c
        return piece

    variants = {"uniform only": lambda x: x[:, 0], "rastrigin (jnp.cos)": ras.rastrigin_reference,
                "rastrigin (cos_2pi)": ras.rastrigin}
    return {name: _scan(piece_of(f), updates) for name, f in variants.items()}


def write_strategy(**kwargs):
    """The SyS-MPGPE of the ``write`` experiment: paper protocol, standard step sizes."""
    return common.strategy("SysMPGPE", N, rates="standard", **kwargs)


@contextlib.contextmanager
def take_components_as(form: str):
    """Trace with :data:`jpgpe.platforms.TAKE_COMPONENTS` set to ``form`` on every platform."""
    from jpgpe import platforms

    saved = dict(platforms.TAKE_COMPONENTS)
    platforms.TAKE_COMPONENTS.update(cpu=form, default=form)
    try:
        yield
    finally:
        platforms.TAKE_COMPONENTS.update(saved)


def scatter_write(strategy):
    """``strategy`` (a one-pair SyS-MPGPE) as a :class:`ScatterWrite`: the same fields, its
    fused update writing by a scatter."""
    import dataclasses

    return _scatter_class()(**{f.name: getattr(strategy, f.name)
                               for f in dataclasses.fields(strategy)})


@functools.cache
def _scatter_class():
    """SyS-MPGPE whose fused update writes the moving entries by a scatter (``.at[c, i].set``)
    instead of :func:`jpgpe.updates.fused_update`'s masked select; the step, the floors and
    the renormalisation are :mod:`jpgpe.updates`'. Its own class, so it compiles apart."""
    import dataclasses

    import jax.numpy as jnp

    import jpgpe
    from jpgpe import updates
    from jpgpe.distributions import Mixture

    @dataclasses.dataclass(frozen=True, repr=False)
    class ScatterWrite(jpgpe.SysMPGPE):
        def _fused_update(self, mixture, ask, per_pair, lr, ok):
            entries = updates.as_groups(ask.chosen)
            new = updates.tree_select(ok, updates.floor(updates.step(entries, per_pair, lr)),
                                      entries)
            at = (ask.components[0], jnp.arange(mixture.means.shape[-1]))
            put = lambda leaf, k: leaf.at[at].set(new[k][0], unique_indices=True)  # noqa: E731
            weights = put(mixture.weights, "weights")
            weights = jnp.where(ok, jnp.maximum(weights, updates.MIN_WEIGHT), weights)
            sums = jnp.where(ok, weights.sum(-2, keepdims=True), 1.0)
            return Mixture(weights=weights / sums, means=put(mixture.means, "means"),
                           stds=put(mixture.stds, "stds"))

    return ScatterWrite


def write_variants(updates):
    """Whole SyS-MPGPE paper-protocol steps (the strategy's ask, Rastrigin, its tell, in
    :func:`jpgpe.loop.steps.bare_loop`), each with one gather and one write."""
    from jpgpe.tasks.rastrigin import rastrigin

    def loop_of(strategy, form):
        runs = common.bare_runs(strategy, rastrigin, updates)

        def traced(keys, states):
            with take_components_as(form):
                return runs(states, keys)
        return traced

    s = write_strategy()
    out = {}
    for gather, form in (("take", "gather"), ("one-hot", "one_hot")):
        for write, strategy in (("masked select", s), ("scatter", scatter_write(s))):
            out[f"gather {gather}, write {write}"] = loop_of(strategy, form)
    return out


def prune_variants(updates):
    """Whole SyS-MPGPE paper-protocol steps: with the transform ``prune(0.0)`` chained (the
    pruning step compiled in, pruning nothing) and without it (the default)."""
    from jpgpe import transforms
    from jpgpe.tasks.rastrigin import rastrigin

    def loop_of(strategy):
        runs = common.bare_runs(strategy, rastrigin, updates)
        return lambda keys, states: runs(states, keys)

    s = write_strategy()
    return {"chain(prune(0.0)) (compiled in)": loop_of(transforms.chain(s, transforms.prune(0.0))),
            "no transform (the default)": loop_of(s)}


def _word_cells(weights):
    """The components' cells of a 32-bit word: (K - 1, n) uint32 edges in proportion to π."""
    import jax.numpy as jnp

    cdf = jnp.cumsum(weights, axis=-2)
    top = jnp.nextafter(jnp.float32(2.0**32), 0.0)
    return jnp.clip(cdf[:-1] / cdf[-1] * 2.0**32, 0.0, top).astype(jnp.uint32)


def _normal_of(u):
    import math

    import jax
    import jax.numpy as jnp

    bound = jnp.nextafter(jnp.float32(1.0), 0.0)
    return math.sqrt(2.0) * jax.scipy.special.erfinv(jnp.clip(2.0 * u - 1.0, -bound, bound))


def _one_word(key, weights, shape, lookup):
    """Component and normal from one 32-bit word: its cell gives k, its place in the cell
    (uniform given k) the noise; ``lookup(edges, deltas, mask, k)`` -> (cell start, width)."""
    import jax
    import jax.numpy as jnp

    words = jax.random.bits(key, shape, jnp.uint32)
    edges = _word_cells(weights)
    zero = jnp.zeros_like(edges[:1])
    deltas = jnp.diff(jnp.concatenate([zero, edges, zero]), axis=0)  # K widths; the top wraps
    mask = words[..., None, :] >= edges
    k = mask.sum(-2)
    low, width = lookup(edges, deltas, mask, k)
    width = jnp.where(width == 0, jnp.float32(2.0**32), width.astype(jnp.float32))
    return k, _normal_of(((words - low).astype(jnp.float32) + 0.5) / width)


def _cells_by_gather(edges, deltas, mask, k):
    import jax.numpy as jnp

    from jpgpe import distributions as dist

    low = dist.take_components(jnp.concatenate([jnp.zeros_like(edges[:1]), edges]), k)
    return low, dist.take_components(deltas, k)


def _cells_by_sums(edges, deltas, mask, k):
    import jax.numpy as jnp

    low = jnp.where(mask, deltas[:-1], jnp.uint32(0)).sum(-2, dtype=jnp.uint32)
    onehot = k[..., None, :] == jnp.arange(deltas.shape[0])[:, None]
    return low, jnp.where(onehot, deltas, jnp.uint32(0)).sum(-2, dtype=jnp.uint32)


def sampler_variants(updates):
    """A mixture draw per update (component and noise for one pair of n parameters, K
    components, π changing every update so nothing is hoisted out of the loop, the chosen
    π, μ, σ gathered as the strategy does): jpgpe's two random words per draw against
    one word for both, its cell looked up by gathers or by sums over the compare mask."""
    import jax
    import jax.numpy as jnp

    from jpgpe import distributions as dist

    def separate(key, weights, shape):
        u, z = dist._uniforms_and_normals(key, shape, jnp.float32)
        return dist._components_from_uniform(dist.Mixture(weights, weights, weights), u), z

    def piece_of(draw):
        def piece(key, weights):
            k, z = draw(key, weights, (1, N))
            chosen = [dist.take_components(weights, k) for _ in range(3)]
            out = jnp.sum(z * chosen[2]) + jnp.sum(chosen[0] + chosen[1])
            return out, weights * (1.0 + 1e-7 * out)

        return piece

    variants = {"two words (jpgpe)": separate,
                "one word, cell by gathers": lambda k, w, s: _one_word(k, w, s, _cells_by_gather),
                "one word, cell by mask sums": lambda k, w, s: _one_word(k, w, s, _cells_by_sums),
                "normal only (no choice)": lambda k, w, s: (jnp.zeros(s, jnp.int32),
                                                            jax.random.normal(k, s))}
    return {name: _scan(piece_of(f), updates) for name, f in variants.items()}


def _onehot_sum(c, g):  # what the dense tell does: one (P, K, n) masked reduction
    import jax.numpy as jnp

    from jpgpe import distributions as dist
    return jnp.sum(jnp.where(dist.component_mask(c, K), g[:, None, :], 0.0), axis=0)


def _sibling_sums(c, g):  # K reductions of the same inputs (XLA may fuse them into one pass)
    import jax.numpy as jnp
    return jnp.stack([jnp.sum(jnp.where(c == k, g, 0.0), axis=0) for k in range(K)])


def _scatter_add(c, g):
    import jax.numpy as jnp
    return jnp.zeros((K, g.shape[1]), g.dtype).at[c, jnp.arange(g.shape[1])].add(g)


def _einsum(c, g):
    import jax
    import jax.numpy as jnp
    return jnp.einsum("pki,pi->ki", jax.nn.one_hot(c, K, axis=1, dtype=g.dtype), g)


#: per-component sums of per-pair contributions: (P, n) ints in [0, K), (P, n) -> (K, n)
ACCUMULATE = {"one-hot sum": _onehot_sum, "sibling sums": _sibling_sums,
              "scatter-add": _scatter_add, "einsum": _einsum}


def accumulate_variants(updates, pairs=10_000, n=2000):
    """Many pairs, K > 1 (one run): sum per-pair (P, n) contributions into (K, n) per component."""
    import jax

    def piece_of(acc):
        def piece(k, carry):
            kc, kg = jax.random.split(k)
            c = jax.random.randint(kc, (pairs, n), 0, K)
            g = jax.random.normal(kg, (3, pairs, n))
            return sum(acc(c, g[j]) for j in range(3)), carry
        return piece

    variants = {"draw only": lambda c, g: g[:K], **ACCUMULATE}
    return {name: _scan(piece_of(f), updates) for name, f in variants.items()}


EXPERIMENTS = {"rng": rng_variants, "choice": choice_variants, "cos": cos_variants,
               "write": write_variants, "accumulate": accumulate_variants,
               "prune": prune_variants, "sampler": sampler_variants}


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("experiment", choices=[*EXPERIMENTS, "all"])
    p.add_argument("--updates", type=int, default=None, help="updates per timing (default 2000; --quick 64)")
    args = p.parse_args(argv)
    updates = args.updates or (64 if args.quick else 2000)
    repeats = args.repeats or (3 if args.quick else 7)

    import jax
    import jax.numpy as jnp

    names = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
    keys = jax.random.split(jax.random.key(args.seed), RUNS)
    carries = {"rng": jnp.zeros(RUNS), "cos": jnp.zeros(RUNS),
               "choice": jnp.full((RUNS, K, N), 1.0 / K), "sampler": jnp.full((RUNS, K, N), 1.0 / K)}
    if {"write", "prune"} & set(names):  # the strategy's initial states
        carries["write"] = carries["prune"] = common.init_states(
            write_strategy(), jax.random.key(args.seed), RUNS)[0]
    print("#", common.describe_machine())
    results = {}
    for name in names:
        if name == "accumulate":  # one run with many pairs, not 100 runs of one pair
            sizes = (dict(pairs=1000, n=200) if args.quick else
                     {} if common.backend() != "cpu" else dict(pairs=10_000, n=200))
            steps = max(updates // 200, 2)
            variants, run_keys, carry = accumulate_variants(steps, **sizes), keys[:1], jnp.zeros(1)
        else:
            variants, run_keys, carry, steps = EXPERIMENTS[name](updates), keys, carries[name], updates
        calls = {}
        for label, fn in variants.items():
            compiled, _ = common.compile_jit(fn, run_keys, carry)
            calls[label] = (lambda f=compiled, a=(run_keys, carry): f(*a))
        timed = common.interleaved(calls, repeats)
        rows = [{"experiment": name, "variant": label, "us_per_update": 1e6 * st["median_s"] / steps,
                 "iqr_us": 1e6 * st["iqr_s"] / steps} for label, st in timed.items()]
        reporting.print_table(rows, ["experiment", "variant", "us_per_update", "iqr_us"],
                              align="right")
        results[name] = rows
    path = common.write_json("microbench", {"config": {"runs": RUNS, "num_params": N, "num_components": K,
                                                       "updates_per_timing": updates, "repeats": repeats},
                                            "results": results}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
