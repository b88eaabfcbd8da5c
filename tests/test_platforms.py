"""Tests of jpgpe.platforms's scan unroll: every unroll it can choose gives the results of unroll
1, and a program traced once holds both choices but compiles to one of them per platform."""

import re

import jax
import jax.numpy as jnp
import numpy as np

from jpgpe import platforms

BATCHES = [1, 20, 2000, 20000, 2**18, 2**18 + 1, 2**20, 2**24]
STEPS = 40  # a multiple of no unroll in the table but 4, and shorter than none of them


def _trip_counts(compiled_text):
    return [int(n) for n in re.findall(r'known_trip_count":\{"n":"(\d+)"', compiled_text)]


def _damped_scan(unroll, x):
    """A stand-in for a simulator's episode: a nonlinear recurrence over STEPS steps."""
    def body(c, _):
        c = c + 0.01 * jnp.sin(3.0 * c) - 0.001 * c * c
        return c, c
    return jax.lax.scan(body, x, None, length=STEPS, unroll=unroll)


def test_unrolls_are_positive_and_fall_with_the_batch():
    for b in BATCHES:
        for simulator in ("analytic", "mjx"):
            assert platforms.scan_unroll_for(simulator, b, "cpu") == 1
        assert platforms.scan_unroll_for("mjx", b, "gpu") == 1
    gpu = [platforms.scan_unroll_for("analytic", b, "gpu") for b in BATCHES]
    # the measured choice (docs/PERFORMANCE.md, "Analytic twin on GPUs"), written out here
    # rather than read from platforms.TWIN_GPU_UNROLL: 16 up to 2^18 rollouts, then 4
    assert gpu == [16, 16, 16, 16, 16, 4, 4, 4]


def _all_unrolls():
    return sorted({platforms.scan_unroll_for(s, b, p) for s in ("analytic", "mjx")
                   for b in BATCHES for p in ("cpu", "gpu")})


def test_every_unroll_it_chooses_gives_the_results_of_unroll_one():
    x = jnp.linspace(-2.0, 2.0, 16)
    ref_last, ref_all = jax.jit(lambda x: _damped_scan(1, x))(x)
    assert len(_all_unrolls()) > 1
    for unroll in _all_unrolls():
        last, every = jax.jit(lambda x, u=unroll: _damped_scan(u, x))(x)
        np.testing.assert_array_equal(np.asarray(last), np.asarray(ref_last))
        np.testing.assert_array_equal(np.asarray(every), np.asarray(ref_all))


def test_pendulum_twin_does_not_depend_on_the_unroll():
    """Every unroll the table picks for the twin gives the returns and angles of unroll 1."""
    from jpgpe.tasks.pendulum import Pendulum

    unrolls = sorted({platforms.scan_unroll_for("analytic", b, p) for b in BATCHES
                      for p in ("cpu", "gpu")})
    w = np.random.default_rng(3).uniform(-20, 20, (6, 3))
    base = Pendulum(simulator="analytic", num_steps=123, scan_unroll=1)
    for unroll in unrolls[1:]:
        task = Pendulum(simulator="analytic", num_steps=123, scan_unroll=unroll)
        np.testing.assert_array_equal(np.asarray(task.rollout(w)), np.asarray(base.rollout(w)))
        np.testing.assert_array_equal(np.asarray(task.trajectories(w)["qpos"]),
                                      np.asarray(base.trajectories(w)["qpos"]))


def test_platform_choice_is_traced_twice_and_compiled_once():
    """Where CPU and GPU differ the lowered program holds both; the CPU build keeps one."""
    batch = 4
    assert platforms.scan_unroll_for("analytic", batch, "cpu") == 1
    assert platforms.scan_unroll_for("analytic", batch, "gpu") > 1
    traced = []

    def fn(unroll, x):
        traced.append(unroll)
        return _damped_scan(unroll, x)[0]

    x = jnp.linspace(-1.0, 1.0, batch)
    lowered = jax.jit(lambda x: platforms.scan_unroll(fn, "analytic", batch, x)).lower(x)
    assert sorted(traced) == [1, platforms.scan_unroll_for("analytic", batch, "gpu")]
    assert "stablehlo.case" in lowered.as_text()
    compiled = lowered.compile()
    text = compiled.as_text()
    assert "conditional" not in text
    assert _trip_counts(text) == [STEPS]  # one loop, one step per iteration: unroll 1
    np.testing.assert_array_equal(np.asarray(compiled(x)), np.asarray(fn(1, x)))


def test_no_platform_choice_where_platforms_agree():
    traced = []

    def fn(unroll, x):
        traced.append(unroll)
        return _damped_scan(unroll, x)[0]

    lowered = jax.jit(lambda x: platforms.scan_unroll(fn, "mjx", 4, x)).lower(jnp.zeros(4))
    assert traced == [1]
    assert "stablehlo.case" not in lowered.as_text()


def _loops(fn, *args) -> int:
    return jax.jit(fn).lower(*args).compile().as_text().count(" while(")


def test_jpgpe_lowers_threefry_without_its_cpu_loop_and_puts_jax_s_rule_back():
    """Inside cpu_lowerings a CPU program draws its random numbers without the loop of
    rounds JAX's CPU rule emits (one while per threefry call), outside JAX's rule is in
    force again, and the bits are the same."""
    import pytest

    if platforms.THREEFRY_CPU is None or jax.default_backend() != "cpu":
        pytest.skip("this JAX lays out its lowerings otherwise, or this is not a CPU")
    table, primitive, _ = platforms.THREEFRY_CPU
    before = table[primitive]
    draw = lambda k: jax.random.normal(k, (3, 5))  # noqa: E731
    key = jax.random.key(3)
    assert _loops(draw, key) >= 1
    with platforms.cpu_lowerings():
        with platforms.cpu_lowerings():  # nested (or another thread's): still in force after
            pass
        assert _loops(lambda k: jax.random.normal(k, (3, 5)), key) == 0
        inside = jax.jit(lambda k: jax.random.normal(k, (3, 5)))(key)
    assert table[primitive] is before
    np.testing.assert_array_equal(inside, jax.jit(draw)(key))


def test_optimize_gives_the_same_bits_with_jax_s_cpu_rule(monkeypatch):
    """optimize compiled with jpgpe's lowering and with JAX's own (THREEFRY_CPU None):
    the same runs, bit for bit (fresh fitness objects, so both compile)."""
    import jpgpe
    from jpgpe.tasks.rastrigin import rastrigin

    s = jpgpe.SysMPGPE(6, (-5.12, 5.12), num_components=3)
    kw = dict(num_evaluations=2 * 40, num_runs=3, num_log_points=5, progress=False)
    ours = jpgpe.optimize(s, lambda x: rastrigin(x), jax.random.key(0), **kw)
    monkeypatch.setattr(platforms, "THREEFRY_CPU", None)
    theirs = jpgpe.optimize(s, lambda x: rastrigin(x), jax.random.key(0), **kw)
    for name in ("best_reward", "best_params", "center_params", "mean_reward", "center_reward"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
