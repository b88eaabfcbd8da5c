"""Tests of jpgpe.rl policies: shapes, the action range, the flat view's round trip, the
function adapter, flax (linen, nnx) and equinox modules (when installed), and bad input."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe import rl

KEY = jax.random.PRNGKey(0)


def tree_equal(a, b):
    same = jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    return same and all(np.array_equal(np.asarray(x), np.asarray(y))
                        for x, y in zip(jax.tree_util.tree_leaves(a),
                                        jax.tree_util.tree_leaves(b)))


def test_linear_policy_shapes_and_values():
    policy = rl.LinearPolicy(5, 2)
    params = policy.init(KEY)
    assert params["kernel"].shape == (5, 2) and params["bias"].shape == (2,)
    assert policy.num_params == 12 and params["kernel"].dtype == jnp.float32
    obs = jnp.arange(5.0) / 5
    np.testing.assert_array_equal(np.asarray(policy.apply(params, obs)),
                                  np.asarray(jnp.tanh(obs @ params["kernel"] + params["bias"])))
    batch = jax.vmap(policy.apply, in_axes=(None, 0))(params, jnp.ones((7, 5)))
    assert batch.shape == (7, 2)
    assert not np.array_equal(np.asarray(policy.init(jax.random.PRNGKey(1))["kernel"]),
                              np.asarray(params["kernel"]))


def test_mlp_policy_shapes_and_values():
    policy = rl.MLPPolicy(3, 2, hidden=(8, 4), activation=jax.nn.relu)
    params = policy.init(KEY)
    assert [layer["kernel"].shape for layer in params] == [(3, 8), (8, 4), (4, 2)]
    assert policy.num_params == 3 * 8 + 8 + 8 * 4 + 4 + 4 * 2 + 2
    obs = np.array([0.3, -1.2, 2.0], np.float32)
    h = obs
    for layer in params[:-1]:
        h = np.maximum(h @ np.asarray(layer["kernel"]) + np.asarray(layer["bias"]), 0)
    want = np.tanh(h @ np.asarray(params[-1]["kernel"]) + np.asarray(params[-1]["bias"]))
    np.testing.assert_allclose(np.asarray(policy.apply(params, obs)), want, rtol=1e-6)
    assert rl.MLPPolicy(3, 2, hidden=()).num_params == rl.LinearPolicy(3, 2).num_params
    assert rl.MLPPolicy(4, 1).num_params == 4 * 64 + 64 + 64 * 64 + 64 + 64 + 1


@pytest.mark.parametrize("make", [rl.LinearPolicy, lambda o, a, **kw: rl.MLPPolicy(
    o, a, hidden=(6,), **kw)], ids=["linear", "mlp"])
def test_actions_lie_in_the_action_range(make):
    low, high = np.float32([-2.0, 0.0, 10.0]), np.float32([1.0, 0.5, 10.1])
    policy = make(4, 3, action_low=low, action_high=high)
    params = jax.tree_util.tree_map(lambda x: 50 * jnp.sign(x) + x,
                                    policy.init(jax.random.PRNGKey(3)))
    obs = 10 * jax.random.normal(KEY, (200, 4))
    actions = np.asarray(jax.vmap(policy.apply, in_axes=(None, 0))(params, obs))
    assert actions.shape == (200, 3)
    assert np.all(actions >= low) and np.all(actions <= high)
    # saturated controls reach both ends; zero parameters give the middle
    assert np.allclose(actions.min(0), low, atol=1e-5) and np.allclose(actions.max(0), high,
                                                                       atol=1e-5)
    zero = jax.tree_util.tree_map(jnp.zeros_like, params)
    np.testing.assert_allclose(np.asarray(policy.apply(zero, obs[0])), (low + high) / 2,
                               rtol=1e-6)


@pytest.mark.parametrize("policy", [rl.LinearPolicy(3, 2), rl.MLPPolicy(3, 2, hidden=(5, 4)),
                                    rl.FunctionPolicy(lambda p, o: p["a"] @ o + p["b"][0],
                                                      {"a": jnp.ones((1, 3)),
                                                       "b": (jnp.zeros(1), jnp.zeros(2))})],
                         ids=["linear", "mlp", "function"])
def test_flatten_unflatten_round_trip(policy):
    params = policy.init(KEY)
    flat = policy.flatten(params)
    assert flat.shape == (policy.num_params,) and flat.dtype == jnp.float32
    assert tree_equal(policy.unflatten(flat), params)
    vec = jnp.arange(policy.num_params, dtype=jnp.float32)
    np.testing.assert_array_equal(np.asarray(policy.flatten(policy.unflatten(vec))), vec)
    # every entry lands somewhere, once: the pytree holds exactly the flat vector's values
    leaves = jax.tree_util.tree_leaves(policy.unflatten(vec))
    np.testing.assert_array_equal(np.sort(np.concatenate([np.ravel(x) for x in leaves])), vec)
    with jax.enable_x64(True):  # a float64 search drives the float32 policy
        as64 = policy.unflatten(jnp.asarray(vec, jnp.float64))
    assert all(x.dtype == jnp.float32 for x in jax.tree_util.tree_leaves(as64))
    batched = jax.vmap(policy.unflatten)(jnp.stack([vec, vec + 1]))
    assert jax.tree_util.tree_leaves(batched)[0].shape[0] == 2
    assert jax.jit(policy.unflatten)(vec) is not None


def test_function_policy_returns_its_example():
    example = {"w": jnp.full((2,), 0.5)}
    policy = rl.FunctionPolicy(lambda p, o: p["w"] * o, example, action_size=2)
    assert tree_equal(policy.init(KEY), example) and policy.obs_size is None
    np.testing.assert_array_equal(np.asarray(policy(example, jnp.ones(2))), [0.5, 0.5])


def test_bad_policy_input_is_refused():
    with pytest.raises(ValueError, match="obs_size must be an integer >= 1"):
        rl.LinearPolicy(0, 1)
    with pytest.raises(TypeError, match="action_size must be an integer >= 1"):
        rl.MLPPolicy(2, 1.5)
    with pytest.raises(ValueError, match=r"hidden\[1\] must be an integer >= 1"):
        rl.MLPPolicy(2, 1, hidden=(4, 0))
    with pytest.raises(TypeError, match="hidden must be a sequence"):
        rl.MLPPolicy(2, 1, hidden=8)
    with pytest.raises(ValueError, match="action_low < action_high"):
        rl.LinearPolicy(2, 2, action_low=[0, 1], action_high=[1, 1])
    with pytest.raises(ValueError, match=r"arrays of shape \(2,\)"):
        rl.LinearPolicy(2, 2, action_low=[0, 0, 0])
    with pytest.raises(TypeError, match="dtype must be a floating-point dtype"):
        rl.LinearPolicy(2, 2, param_dtype=jnp.int32)
    with pytest.raises(TypeError, match="apply_fn must be callable"):
        rl.FunctionPolicy(3, jnp.zeros(2))
    with pytest.raises(TypeError, match="floating-point"):
        rl.FunctionPolicy(lambda p, o: o, {"n": jnp.arange(3)})
    with pytest.raises(ValueError, match="no array leaves"):
        rl.FunctionPolicy(lambda p, o: o, {})
    policy = rl.LinearPolicy(2, 1)
    with pytest.raises(ValueError, match=r"shape \(3,\), got \(2, 3\); for a batch use jax.vmap"):
        policy.unflatten(jnp.zeros((2, 3)))
    with pytest.raises(ValueError, match="must have the structure of init's pytree"):
        policy.flatten({"kernel": jnp.zeros((2, 1))})


# --------------------------------------------------------------------------- flax, equinox


def test_flax_linen_module():
    nn = pytest.importorskip("flax.linen")

    class Net(nn.Module):
        @nn.compact
        def __call__(self, x):
            return jnp.tanh(nn.Dense(2)(jnp.tanh(nn.Dense(4)(x))))

    obs = jnp.array([0.1, -0.4, 0.7])
    policy = rl.from_flax(Net(), obs, key=KEY)
    variables = Net().init(KEY, obs)
    assert (policy.obs_size, policy.action_size, policy.num_params) == (3, 2, 3 * 4 + 4 + 4 * 2 + 2)
    params = policy.init(KEY)
    np.testing.assert_array_equal(np.asarray(policy.apply(params, obs)),
                                  np.asarray(Net().apply(variables, obs)))
    assert tree_equal(policy.unflatten(policy.flatten(params)), params)
    shifted = policy.unflatten(policy.flatten(params) + 0.1)
    assert not np.array_equal(np.asarray(policy.apply(shifted, obs)),
                              np.asarray(policy.apply(params, obs)))


def test_flax_nnx_module():
    nnx = pytest.importorskip("flax.nnx")
    model = nnx.Linear(3, 2, rngs=nnx.Rngs(0))
    obs = jnp.array([0.5, 1.0, -2.0])
    policy = rl.from_flax(model, obs)
    assert (policy.obs_size, policy.action_size, policy.num_params) == (3, 2, 8)
    params = policy.init(KEY)
    np.testing.assert_allclose(np.asarray(policy.apply(params, obs)), np.asarray(model(obs)))
    flat = policy.flatten(params)
    out = jax.jit(lambda f: policy.apply(policy.unflatten(f), obs))(jnp.zeros_like(flat))
    np.testing.assert_array_equal(np.asarray(out), np.zeros(2))
    with pytest.raises(TypeError, match="flax.linen.Module or flax.nnx.Module"):
        rl.from_flax(lambda x: x, obs)


def test_equinox_module():
    eqx = pytest.importorskip("equinox")
    model = eqx.nn.MLP(3, 2, 5, 1, key=KEY)
    obs = jnp.array([0.5, 1.0, -2.0])
    policy = rl.from_equinox(model, obs)
    assert (policy.obs_size, policy.action_size, policy.num_params) == (3, 2, 3 * 5 + 5 + 5 * 2 + 2)
    params = policy.init(KEY)
    np.testing.assert_allclose(np.asarray(policy.apply(params, obs)), np.asarray(model(obs)))
    out = jax.jit(lambda f: policy.apply(policy.unflatten(f), obs))(
        jnp.zeros(policy.num_params))
    np.testing.assert_array_equal(np.asarray(out), np.zeros(2))
    with pytest.raises(TypeError, match="equinox.Module"):
        rl.from_equinox(lambda x: x, obs)
