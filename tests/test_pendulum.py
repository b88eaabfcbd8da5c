"""Tests of jpgpe.tasks.pendulum: MJX vs analytic twin vs MuJoCo C, the under-powered motor,
the reward zone at the angle wrap, shapes/jit/vmap, determinism, balancing vs spinning."""

import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from jpgpe.tasks import pendulum as pend  # noqa: E402
from jpgpe.tasks.pendulum import Pendulum  # noqa: E402

# Found by a dense random search (2e5 uniform vectors) + local refinement with the analytic
# twin in float64 (experiments/PENDULUM_NOTES.md). Its swing-up and balance is chaotic at the
# upright switch, so the tests look at the median over round-off-sized perturbations.
BALANCING_W = (-1.3669, 15.7276, 10.948)
# Pure energy pumping (u ~ u_max sign(omega)) with a small bias for the first push: it keeps
# adding energy, so once over the top it spins faster and faster.
SPINNING_W = (1.0, 0.0, 20.0)


def _x64():
    return jax.enable_x64(True)


# --------------------------------------------------------------------------- constants / API


def test_constants_and_model():
    assert pend.PENDULUM_INIT_INTERVAL == (-20.0, 20.0)
    assert pend.NUM_PARAMS == 3
    task = Pendulum()
    assert task.num_steps == 2000 and task.dt == 0.01 and task.max_return == 2000
    assert task.u_max == pytest.approx(task.torque_ratio * 1.0 * 9.81 * 1.0)
    # The torque ratio must hold the pole at the zone's edge but not lift it from below.
    assert math.sin(pend.REWARD_ZONE) < task.torque_ratio < 1.0
    import mujoco

    m = task.mj_model()
    assert m.nq == 1 and m.nv == 1 and m.nu == 1
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.timestep == pytest.approx(0.01)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    assert m.dof_damping[0] == pytest.approx(task.damping)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    # qM of a point mass at 1 m (+ its tiny own inertia), gravity torque 0 at rest.
    full_m = np.zeros((1, 1))
    mujoco.mj_fullM(m, d, full_m)
    assert full_m[0, 0] == pytest.approx(1.0 + pend.POLE_INERTIA, rel=1e-12)
    d.qpos[0] = 0.5
    mujoco.mj_forward(m, d)
    assert d.qfrc_bias[0] == pytest.approx(9.81 * math.sin(0.5), rel=1e-12)


@pytest.mark.parametrize("bad", [(3,), (4, 2), (2, 3, 1), (0, 3)])
def test_rollout_rejects_bad_shapes(bad):
    task = Pendulum(simulator="analytic", num_steps=5)
    with pytest.raises(ValueError, match="shape|empty"):
        task.rollout(np.zeros(bad))


def test_trajectory_rejects_bad_shape():
    with pytest.raises(ValueError, match=r"\(3,\)"):
        Pendulum(simulator="analytic", num_steps=5).trajectory(np.zeros((1, 3)))


@pytest.mark.parametrize("kwargs", [dict(simulator="ode"), dict(damping=-0.1), dict(num_steps=0),
                                    dict(torque_ratio=0.0), dict(dt=float("nan")),
                                    dict(dtype=jnp.int32), dict(angle_origin="left"),
                                    dict(scan_unroll=0), dict(scan_unroll=2.0),
                                    dict(scan_unroll=True), dict(scan_unroll="fast"),
                                    dict(jacobian="banded")])
def test_constructor_validation(kwargs):
    with pytest.raises(ValueError):
        Pendulum(**kwargs)


def test_float64_without_x64_is_an_error():
    if jax.config.jax_enable_x64:
        pytest.skip("x64 already enabled globally")
    with pytest.raises(ValueError, match="x64"):
        Pendulum(simulator="analytic", dtype=jnp.float64, num_steps=3).rollout(np.zeros((1, 3)))


# --------------------------------------------------------------------------- reward zone / wrap


def test_wrap_angle_range_and_boundaries():
    with _x64():
        x = jnp.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 2 * math.pi,
                       -1e-300, 7.0, -7.0, 1e3])
        w = np.asarray(pend.wrap_angle(x))
        assert np.all(w > -math.pi) and np.all(w <= math.pi)
        # multiples of 2 pi apart from the input
        k = (np.asarray(x) - w) / (2 * math.pi)
        np.testing.assert_allclose(k, np.round(k), atol=1e-9)
        assert w[1] == pytest.approx(math.pi) and w[2] == pytest.approx(math.pi)
        assert w[3] == pytest.approx(math.pi) and w[4] == pytest.approx(math.pi)
        assert w[5] == pytest.approx(0.0, abs=1e-12)
        assert w[7] == pytest.approx(7.0 - 2 * math.pi)


@pytest.mark.parametrize("turns", [-3, -1, 0, 1, 5])
def test_reward_zone_at_wraparound(turns):
    with _x64():
        base = math.pi + 2 * math.pi * turns  # upright, any number of turns
        inside = [0.0, 0.1399, -0.1399, 0.07]
        outside = [0.1401, -0.1401, 0.5, math.pi]  # math.pi away = hanging down
        got_in = np.asarray(pend.in_reward_zone(jnp.array([base + d for d in inside])))
        got_out = np.asarray(pend.in_reward_zone(jnp.array([base + d for d in outside])))
        assert got_in.all(), got_in
        assert not got_out.any(), got_out
        dist = np.asarray(pend.distance_from_upright(jnp.array([base + 0.1, base - 0.1])))
        np.testing.assert_allclose(dist, [0.1, 0.1], atol=1e-9)
    # hanging down and float32 +-pi
    assert not bool(pend.in_reward_zone(jnp.float32(0.0)))
    assert bool(pend.in_reward_zone(jnp.float32(-math.pi)))
    assert bool(pend.in_reward_zone(jnp.float32(math.pi)))


def test_trajectory_reward_matches_zone_and_return():
    task = Pendulum(simulator="analytic", num_steps=1500)
    w = np.array(SPINNING_W)
    tr = task.trajectory(w)
    for key in ("time", "qpos", "angle", "omega", "torque", "reward"):
        assert tr[key].shape == (1500,)
    np.testing.assert_array_equal(np.asarray(tr["reward"]),
                                  np.asarray(pend.in_reward_zone(tr["qpos"])).astype(np.float32))
    assert float(tr["reward"].sum()) == float(task.rollout(w[None])[0])
    assert np.all(np.abs(np.asarray(tr["torque"])) <= task.u_max * (1 + 1e-6))
    assert float(tr["time"][-1]) == pytest.approx(15.0, rel=1e-6)


# --------------------------------------------------------------------------- physics


def _random_controllers(n, seed):
    return np.random.default_rng(seed).uniform(-20, 20, size=(n, 3))


def test_mjx_matches_analytic_float64_full_episode():
    with _x64():
        pa = Pendulum(simulator="analytic", dtype=jnp.float64)
        pm = Pendulum(simulator="mjx", dtype=jnp.float64)
        traj_a = jax.vmap(pa._trajectory_jit)
        traj_m = jax.vmap(pm._trajectory_jit)
        w = jnp.asarray(_random_controllers(6, seed=11), jnp.float64)
        ta, tm = traj_a(w), traj_m(w)
        assert ta["qpos"].dtype == jnp.float64
        # several of these controllers do swing over the top: the comparison is not trivial
        assert float(jnp.max(jnp.abs(ta["qpos"]))) > math.pi
        np.testing.assert_array_less(np.abs(np.asarray(ta["qpos"] - tm["qpos"])), 1e-9)
        np.testing.assert_array_less(np.abs(np.asarray(ta["omega"] - tm["omega"])), 1e-8)
        np.testing.assert_array_equal(np.asarray(pa.rollout(w)), np.asarray(pm.rollout(w)))


def test_analytic_matches_mujoco_c_step():
    """The twin reproduces MuJoCo's own mj_step (implicit damping included)."""
    import mujoco

    with _x64():
        task = Pendulum(simulator="analytic", dtype=jnp.float64, damping=0.3, num_steps=600)
        w = np.array([0.7, -3.0, 4.0])
        tr = task.trajectory(w)
        m = task.mj_model()
        d = mujoco.MjData(m)
        qpos = []
        for _ in range(task.num_steps):
            a = math.pi - (math.pi - d.qpos[0]) % (2 * math.pi)  # (-pi, pi], 0 = down
            d.ctrl[0] = math.tanh(w[0] + w[1] * a + w[2] * d.qvel[0])
            mujoco.mj_step(m, d)
            qpos.append(d.qpos[0])
        np.testing.assert_allclose(np.asarray(tr["qpos"]), qpos, atol=1e-10, rtol=0)


def test_damping_is_implicit():
    """With a huge damping the implicit step stays stable (explicit Euler would blow up)."""
    with _x64():
        b, dt = 500.0, 0.01  # dt * b / I = 5 > 2: explicit Euler diverges
        task = Pendulum(simulator="analytic", dtype=jnp.float64, damping=b, num_steps=50)
        tr = task.trajectory(np.array([20.0, 0.0, 0.0]))  # full positive torque
        omega = np.asarray(tr["omega"])
        # implicit velocity step: omega_1 = dt * u_max / (I + dt b) exactly (from rest)
        assert omega[0] == pytest.approx(dt * task.u_max * math.tanh(20.0) /
                                         (task.inertia + dt * b), rel=1e-12)
        assert np.all(np.abs(omega) < task.u_max / b * 1.01)


def _energy_bound_reversals(r, zone=pend.REWARD_ZONE):
    """Least reversals allowed by the work-energy bound, frictionless, no integrator.

    Between turning points at -A_k and A_{k+1} the motor does at most u_max (A_k + A_{k+1})
    of work, so mgl (cos A_k - cos A_{k+1}) <= u_max (A_k + A_{k+1}). Entering the zone on
    the swing after the n-th reversal needs mgl (cos A_n - cos(pi - zone)) <= u_max (A_n +
    pi - zone). Units: mgl = 1, u_max = r.
    """
    target = math.pi - zone
    amp = 0.0
    for n in range(50):
        if math.cos(amp) - math.cos(target) <= r * (amp + target):
            return n
        # largest A with cos(amp) - cos(A) = r (amp + A), by bisection on (amp, pi)
        lo, hi = amp, math.pi
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if math.cos(amp) - math.cos(mid) <= r * (amp + mid):
                lo = mid
            else:
                hi = mid
        amp = lo
    return 50


def _bang_bang_reversals_mujoco(task, max_steps=20000):
    """Count velocity reversals of full-torque energy pumping in MuJoCo C before the zone."""
    import mujoco

    m = task.mj_model()
    d = mujoco.MjData(m)
    reversals, last = 0, 0.0
    for _ in range(max_steps):
        d.ctrl[0] = 1.0 if d.qvel[0] == 0 else math.copysign(1.0, d.qvel[0])
        mujoco.mj_step(m, d)
        s = math.copysign(1.0, d.qvel[0]) if d.qvel[0] != 0 else 0.0
        if s and last and s != last:
            reversals += 1
        last = s or last
        if abs(math.remainder(d.qpos[0] - math.pi, 2 * math.pi)) < pend.REWARD_ZONE:
            return reversals
    return -1


def test_motor_is_underpowered():
    task = Pendulum()
    # independent physics bound: no controller can do it with fewer than 3 reversals
    assert _energy_bound_reversals(task.torque_ratio) >= 3
    # bang-bang pumping simulated by MuJoCo itself, and by the module's NumPy helper
    n_mj = _bang_bang_reversals_mujoco(task)
    assert n_mj >= 3
    assert pend.energy_pumping_reversals(task.torque_ratio, task.damping, task.dt) == n_mj
    # the same check distinguishes a strong motor: r = 0.8 goes straight up
    assert _energy_bound_reversals(0.8) == 0
    assert _bang_bang_reversals_mujoco(Pendulum(torque_ratio=0.8)) == 0


# --------------------------------------------------------------------------- shapes / jit


@pytest.mark.parametrize("simulator", ["analytic", "mjx"])
def test_rollout_shapes_jit_vmap(simulator):
    task = Pendulum(simulator=simulator, num_steps=600)
    w = np.vstack([_random_controllers(4, seed=1), [SPINNING_W]])
    r = task.rollout(w)
    assert r.shape == (5,) and r.dtype == jnp.float32
    assert np.all((np.asarray(r) >= 0) & (np.asarray(r) <= 600))
    assert np.asarray(r)[-1] > 0  # the spinning controller passes the top within 6 s
    # usable inside someone else's jit and vmap (fitness_fn contract)
    r_jit = jax.jit(task.rollout)(jnp.asarray(w))
    np.testing.assert_array_equal(np.asarray(r_jit), np.asarray(r))
    r_vmap = jax.vmap(task.rollout)(jnp.asarray(w).reshape(5, 1, 3))
    assert r_vmap.shape == (5, 1)
    np.testing.assert_array_equal(np.asarray(r_vmap)[:, 0], np.asarray(r))


def test_rollout_thousands_on_cpu_and_deterministic():
    task = Pendulum(simulator="mjx", num_steps=25)
    w = _random_controllers(4096, seed=2)
    r1 = np.asarray(task.rollout(w))
    r2 = np.asarray(task.rollout(w))
    assert r1.shape == (4096,)
    np.testing.assert_array_equal(r1, r2)


def test_batch_rows_are_independent():
    task = Pendulum(simulator="analytic", num_steps=700)
    w = _random_controllers(64, seed=3)
    full = np.asarray(task.rollout(w))
    rows = np.array([float(task.rollout(w[i:i + 1])[0]) for i in range(0, 64, 8)])
    np.testing.assert_array_equal(full[::8], rows)
    # a controller's return does not depend on its neighbours: shuffling permutes returns
    perm = np.random.default_rng(0).permutation(64)
    np.testing.assert_array_equal(np.asarray(task.rollout(w[perm])), full[perm])


def test_bias_mirror_symmetry():
    """From rest hanging down, (w0, w1, w2) and (-w0, w1, w2) are mirror images."""
    with _x64():
        task = Pendulum(simulator="analytic", dtype=jnp.float64, num_steps=800)
        w = _random_controllers(16, seed=4)
        mirror = w * np.array([-1.0, 1.0, 1.0])
        ta = jax.vmap(task._trajectory_jit)(jnp.asarray(w))
        tb = jax.vmap(task._trajectory_jit)(jnp.asarray(mirror))
        np.testing.assert_allclose(np.asarray(ta["qpos"][:, :300]),
                                   -np.asarray(tb["qpos"][:, :300]), atol=1e-9)


# --------------------------------------------------------------------------- balancing


@pytest.mark.parametrize("simulator", ["analytic", "mjx"])
def test_balancing_controller_beats_spinning(simulator):
    with _x64():
        task = Pendulum(simulator=simulator, dtype=jnp.float64)
        t = task.num_steps
        rng = np.random.default_rng(7)
        wb = np.array(BALANCING_W) * (1 + 1e-9 * rng.standard_normal((8, 3)))
        r_bal = np.asarray(task.rollout(wb))
        r_spin = float(task.rollout(np.array([SPINNING_W]))[0])
        # spinning: many full turns, and only brief passes through the zone
        tr_spin = task.trajectory(np.array(SPINNING_W))
        assert abs(float(tr_spin["qpos"][-1])) > 20 * 2 * math.pi
        assert r_spin < 0.1 * t
        # balancing: a quarter of the episode or more in the zone, a long unbroken stay
        assert np.median(r_bal) > 0.25 * t, r_bal
        assert np.min(r_bal) > 2 * r_spin, (r_bal, r_spin)
        rew = np.asarray(task.trajectory(wb[0])["reward"])
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, rew, 0])))[::2]
        assert runs.max() >= 200  # 2 s upright without a break


# --------------------------------------------------------------------------- speed options


@pytest.mark.parametrize("simulator", ["analytic", "mjx"])
def test_scan_unroll_gives_identical_results(simulator):
    """scan_unroll is a speed knob only: same returns and trajectory, bit for bit."""
    w = np.vstack([_random_controllers(5, seed=12), [SPINNING_W]])
    steps = 203 if simulator == "analytic" else 61  # not a multiple of the unroll
    base = Pendulum(simulator=simulator, num_steps=steps, scan_unroll=1)
    for unroll in (8, "auto"):
        fast = Pendulum(simulator=simulator, num_steps=steps, scan_unroll=unroll)
        assert fast.scan_unroll == unroll
        np.testing.assert_array_equal(np.asarray(fast.rollout(w)), np.asarray(base.rollout(w)))
        ta, tb = base.trajectory(w[-1]), fast.trajectory(w[-1])
        np.testing.assert_array_equal(np.asarray(ta["qpos"]), np.asarray(tb["qpos"]))


def test_auto_scan_unroll_policy():
    """"auto": 1 on CPUs and for MJX; the twin on a GPU by the batch table, never rising."""
    from jpgpe.tasks.pendulum import GPU_TWIN_UNROLL, auto_scan_unroll

    assert Pendulum().scan_unroll == "auto"
    batches = [1, 20, 2000, 20000, 2**18, 2**18 + 1, 2**20, 2**24]
    for b in batches:
        assert auto_scan_unroll("analytic", b, "cpu") == 1
        assert auto_scan_unroll("mjx", b, "cpu") == auto_scan_unroll("mjx", b, "gpu") == 1
    gpu = [auto_scan_unroll("analytic", b, "gpu") for b in batches]
    assert all(k >= 1 for k in gpu) and gpu == sorted(gpu, reverse=True)
    assert GPU_TWIN_UNROLL[-1][0] is None
    for limit, unroll in GPU_TWIN_UNROLL[:-1]:  # each row's own edge
        assert auto_scan_unroll("analytic", limit, "gpu") == unroll


def test_auto_scan_unroll_compiles_one_branch_per_platform():
    """The twin's "auto" rollout holds a per-platform choice; MJX's and explicit ones don't."""
    w = np.zeros((4, 3), np.float32)

    def chooses(task):
        return "stablehlo.case" in task._rollout_jit.lower(w).as_text()

    assert chooses(Pendulum(simulator="analytic", num_steps=7))
    assert not chooses(Pendulum(simulator="analytic", num_steps=7, scan_unroll=1))
    assert not chooses(Pendulum(simulator="mjx", num_steps=7))


def test_mjx_sparse_and_dense_mass_matrix_agree():
    """jacobian="sparse" (elementwise 1x1 factorisation) = "dense" (batched Cholesky)."""
    import mujoco

    assert Pendulum().jacobian == "auto"  # MuJoCo's default: unchanged results by default
    assert Pendulum().mj_model().opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO
    assert Pendulum(jacobian="sparse").mj_model().opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert Pendulum(jacobian="dense").mj_model().opt.jacobian == mujoco.mjtJacobian.mjJAC_DENSE
    with _x64():
        kw = dict(simulator="mjx", dtype=jnp.float64, num_steps=300)
        w = jnp.asarray(np.vstack([_random_controllers(4, seed=13), [SPINNING_W]]), jnp.float64)
        ts = jax.vmap(Pendulum(jacobian="sparse", **kw)._trajectory_jit)(w)
        td = jax.vmap(Pendulum(jacobian="dense", **kw)._trajectory_jit)(w)
        np.testing.assert_allclose(np.asarray(ts["qpos"]), np.asarray(td["qpos"]),
                                   atol=1e-10, rtol=0)
        np.testing.assert_array_equal(np.asarray(ts["reward"]), np.asarray(td["reward"]))


def test_numpy_scalar_settings_build_a_valid_model():
    task = Pendulum(torque_ratio=np.float64(0.2), damping=np.float32(0.5), dt=np.float64(0.005),
                    num_steps=np.int64(3))
    m = task.mj_model()
    assert m.actuator_gear[0, 0] == pytest.approx(0.2 * 9.81)
    assert m.dof_damping[0] == pytest.approx(0.5) and m.opt.timestep == pytest.approx(0.005)
    assert task.rollout(np.zeros((1, 3))).shape == (1,)
