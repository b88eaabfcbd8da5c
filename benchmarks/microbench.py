"""Micro-benchmarks behind the decisions in benchmarks/NOTES.md (paper-protocol sizes).

Each experiment times a few variants of one piece of an update, side by side, in a
jit-compiled ``lax.scan`` vmapped over 100 runs of n = 200 (``accumulate``: one run of
10⁴ pairs, n = 2000 on a GPU, n = 200 on a CPU; 10³ and 200 with --quick), with
interleaved repeats:

    python benchmarks/microbench.py rng       # threefry bits/uniform/normal, 1, 4 or 16 updates per call
    python benchmarks/microbench.py choice    # inverse-CDF component choice: cumsum, running sum, assoc. scan
    python benchmarks/microbench.py cos       # Rastrigin with jnp.cos vs jpgpe's polynomial cos(2πx)
    python benchmarks/microbench.py write     # SyS-MPGPE step: gather by take_along_axis or one-hot,
                                              # write by scatter or masked select
    python benchmarks/microbench.py accumulate  # many pairs, K > 1: per-component sums of (P, n)
                                              # contributions (one-hot, sibling sums, scatter-add, einsum)
    python benchmarks/microbench.py all

It prints µs per update (median and IQR) and writes JSON like every benchmark here.
"""
from __future__ import annotations

try:
    from benchmarks import common
except ImportError:
    import common  # type: ignore[no-redef]

RUNS, N, K = 100, 200, 10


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

    def cumsum(w, u):
        cdf = jnp.cumsum(w, axis=0)
        return (u[:, None, :] * cdf[-1] >= cdf).sum(axis=1).clip(max=K - 1)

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

    variants = {"uniform only": lambda w, u: u, "cumsum": cumsum, "running sum": running,
                "associative scan": assoc}
    return {name: _scan(piece_of(f), updates) for name, f in variants.items()}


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


def write_variants(updates):
    """A SyS-MPGPE paper-protocol step (ask, Rastrigin, sparse tell) with each gather/write."""
    import jax
    import jax.numpy as jnp

    from jpgpe import distributions as dist
    from jpgpe import normalization as norm
    from jpgpe.tasks.rastrigin import rastrigin

    lr_mu, lr_sigma, lr_pi = 0.2, 0.2, 0.1

    def step_of(gather, write):
        def piece(k, carry):
            (w, mu, sd, b, t) = carry
            u, z = dist._uniforms_and_normals(k, (1, N), mu.dtype)
            comps = dist._components_from_uniform(dist.Mixture(w, mu, sd), u)
            if gather == "take":
                w_c, mu_c, sd_c = (dist.take_components(v, comps) for v in (w, mu, sd))
            else:
                mask = dist.component_mask(comps, K)
                w_c, mu_c, sd_c = (jnp.sum(jnp.where(mask, v, 0), axis=-2) for v in (w, mu, sd))
            eps = z * sd_c
            r = rastrigin(jnp.concatenate([mu_c + eps, mu_c - eps]))
            b0 = jnp.where(t == 0, r.mean(), b)
            f_mu, f_sp = norm.symmetric_factors(r[:1], r[1:], b0, r.max(), True, -1.0)
            new_mu = mu_c + lr_mu * f_mu[:, None] * eps
            new_sd = jnp.maximum(sd_c + lr_sigma * jnp.maximum(f_sp, 0)[:, None]
                                 * (eps**2 - sd_c**2) / sd_c, 1e-8)
            new_w = jnp.maximum(w_c + lr_pi * f_sp[:, None], 1e-6)
            if write == "scatter":
                idx = (comps[0], jnp.arange(N))
                put = lambda leaf, v: leaf.at[idx].set(v[0], unique_indices=True)
            else:
                mask = dist.component_mask(comps, K)[0]
                put = lambda leaf, v: jnp.where(mask, v, leaf)
            w2 = jnp.maximum(put(w, new_w), 1e-6)
            carry = (w2 / w2.sum(0), put(mu, new_mu), put(sd, new_sd),
                     norm.moving_average(b0, r.mean(), 0.9), t + 1)
            return r, carry
        return piece

    out = {}
    for gather in ("take", "one-hot"):
        for write in ("masked select", "scatter"):
            out[f"gather {gather}, write {write}"] = _scan(step_of(gather, write), updates)
    return out


def _onehot_sum(c, g):  # what the dense tell does today: one (P, K, n) masked reduction
    import jax.numpy as jnp
    mask = c[:, None, :] == jnp.arange(K)[:, None]
    return jnp.sum(jnp.where(mask, g[:, None, :], 0.0), axis=0)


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
               "write": write_variants, "accumulate": accumulate_variants}


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("experiment", choices=[*EXPERIMENTS, "all"])
    p.add_argument("--updates", type=int, default=None, help="updates per timing (default 2000; --quick 64)")
    args = p.parse_args(argv)
    updates = args.updates or (64 if args.quick else 2000)
    repeats = args.repeats or (3 if args.quick else 7)

    import jax
    import jax.numpy as jnp

    keys = jax.random.split(jax.random.key(args.seed), RUNS)
    w = jnp.full((RUNS, K, N), 1.0 / K)
    mu = jnp.broadcast_to(jnp.linspace(-4.6, 4.6, K)[None, :, None], (RUNS, K, N))
    sd = jnp.full((RUNS, K, N), 0.72)
    carries = {"rng": jnp.zeros(RUNS), "cos": jnp.zeros(RUNS), "choice": w,
               "write": (w, mu, sd, jnp.zeros(RUNS), jnp.zeros(RUNS, jnp.int32))}
    names = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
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
        common.print_table(rows, ["experiment", "variant", "us_per_update", "iqr_us"])
        results[name] = rows
    path = common.write_json("microbench", {"config": {"runs": RUNS, "num_params": N, "num_components": K,
                                                       "updates_per_timing": updates, "repeats": repeats},
                                            "results": results}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
