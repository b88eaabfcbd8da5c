"""Tests of jpgpe.rl.envs: the protocol check (clear errors before anything is traced for real),
size discovery, dict observations, and from_playground's backend choice and install hint
(the Playground runs themselves: tests/test_rl_playground.py)."""
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import pytest

from jpgpe import rl
from jpgpe import imports
from jpgpe.rl import envs


class State(NamedTuple):
    obs: object
    reward: jax.Array
    done: jax.Array


class Env:
    """A configurable do-nothing environment: ``obs`` is made by ``make_obs(t)``."""

    def __init__(self, make_obs=lambda t: jnp.zeros(3) + t, action_size=2, reward_shape=(),
                 step_changes=None):
        self.make_obs, self.reward_shape, self.step_changes = make_obs, reward_shape, step_changes
        if action_size is not None:
            self.action_size = action_size

    def reset(self, key):
        del key
        return State(self.make_obs(0.0), jnp.zeros(self.reward_shape), jnp.zeros(()))

    def step(self, state, action):
        new = State(self.make_obs(1.0), jnp.sum(action) + jnp.zeros(self.reward_shape),
                    state.done)
        return self.step_changes(new) if self.step_changes else new


class NoDone(NamedTuple):
    obs: jax.Array
    reward: jax.Array


class NoDoneEnv:
    action_size = 1

    def reset(self, key):
        return NoDone(jnp.zeros(2), jnp.zeros(()))

    def step(self, state, action):
        return state


def test_spec_of_a_good_env():
    spec = rl.check_env(Env())
    assert spec == rl.EnvSpec(3, 2, jnp.dtype(jnp.float32), None)
    # action_size from the caller where the env has none
    assert rl.check_env(Env(action_size=None), action_size=4).action_size == 4
    # the pendulum is one such environment
    from jpgpe.tasks.pendulum import PendulumEnv

    assert rl.check_env(PendulumEnv(simulator="analytic"))[:2] == (2, 1)


def test_dict_observations_need_a_key():
    env = Env(make_obs=lambda t: {"state": jnp.zeros(4) + t, "privileged": jnp.zeros(6)})
    with pytest.raises(TypeError, match=r"dict with keys \['privileged', 'state'\]; choose"):
        rl.check_env(env)
    assert rl.check_env(env, obs_key="state").obs_size == 4
    assert rl.check_env(env, obs_key="privileged").obs_size == 6
    with pytest.raises(ValueError, match="obs_key='pixels' is not a key"):
        rl.check_env(env, obs_key="pixels")
    with pytest.raises(ValueError, match="obs_key='state' was given but the env's observation "
                                         "is an array"):
        rl.check_env(Env(), obs_key="state")


@pytest.mark.parametrize("env, error, message", [
    (object(), TypeError, "env must have a reset method"),
    (NoDoneEnv(), TypeError, r"fields \['obs', 'reward', 'done'\].*NoDone has no \['done'\]"),
    (Env(make_obs=lambda t: jnp.zeros((2, 3))), ValueError, r"obs must be a vector.*\(2, 3\)"),
    (Env(make_obs=lambda t: jnp.zeros(3, jnp.int32)), TypeError,
     "obs must be floating point, got dtype int32"),
    (Env(make_obs=lambda t: (jnp.zeros(2), jnp.zeros(1))), TypeError,
     "obs must be an array, got tuple"),
    (Env(reward_shape=(2,)), ValueError, r"reward must be a scalar.*got \(2,\)"),
    (Env(action_size=None), TypeError, "Env has no action_size and none was given"),
    (Env(action_size=0), TypeError, "action_size must be an integer >= 1, got 0"),
    (Env(step_changes=lambda s: s._replace(done=jnp.zeros((), jnp.int32))), ValueError,
     r"state\.done is float32\(\) after reset but int32\(\) after step"),
    (Env(step_changes=lambda s: (s, 0)), TypeError, "env.step.*must return a state with fields"),
], ids=["no-methods", "no-done", "obs-matrix", "obs-int", "obs-tuple", "reward-vector",
        "no-action-size", "zero-action-size", "step-dtype", "step-structure"])
def test_protocol_errors_name_the_fault(env, error, message):
    with pytest.raises(error, match=message):
        rl.check_env(env)


def test_step_structure_change_is_refused():
    class Extra(NamedTuple):
        obs: jax.Array
        reward: jax.Array
        done: jax.Array
        t: jax.Array

    env = Env(step_changes=lambda s: Extra(*s, jnp.zeros(())))
    with pytest.raises(ValueError, match="structure"):
        rl.check_env(env)


# --------------------------------------------------------------------------- from_playground


def test_from_playground_without_playground_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_playground", None)  # import fails
    with pytest.raises(ImportError, match=r'pip install "jpgpe\[rl\]"'):
        rl.from_playground("PendulumSwingup")


def test_importing_jpgpe_rl_loads_no_optional_package():
    import subprocess

    code = ("import sys, jpgpe, jpgpe.rl; bad = [m for m in ('mujoco_playground', 'flax', "
            "'equinox', 'mujoco') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize("given, warp, want", [
    ({}, False, "jax"), ({}, True, "jax"), ({"impl": "jax"}, False, "jax"),
    ({"impl": "warp"}, True, "warp")])
def test_from_playground_runs_mjx_in_jax_unless_warp_is_asked_for(monkeypatch, given, warp,
                                                                   want):
    """MJX in JAX on every machine (a CUDA GPU too, where Playground's own default is
    Warp); Warp only when asked for and installed."""
    registry = pytest.importorskip("mujoco_playground").registry
    seen = {}
    monkeypatch.setattr(envs, "_has_warp", lambda: warp)
    monkeypatch.setattr(registry, "load",
                        lambda name, config_overrides=None: seen.update(
                            name=name, overrides=config_overrides))
    rl.from_playground("CartpoleSwingup", **given, episode_length=7)
    assert seen["name"] == "CartpoleSwingup"
    assert seen["overrides"]["impl"] == want and seen["overrides"]["episode_length"] == 7


def test_from_playground_on_a_gpu_without_warp_says_what_to_do(monkeypatch):
    """The CUDA machine without warp-lang that used to fail inside MJX: the default runs
    (MJX in JAX), and asking for Warp says how to get it."""
    registry = pytest.importorskip("mujoco_playground").registry
    monkeypatch.setattr(envs, "_has_warp", lambda: False)
    monkeypatch.setattr(jax, "devices", lambda *a: ["cuda:0"])  # a CUDA backend, simulated
    seen = {}
    monkeypatch.setattr(registry, "load", lambda name, config_overrides=None: seen.update(
        overrides=config_overrides))
    rl.from_playground("PendulumSwingup")
    assert seen["overrides"]["impl"] == "jax"
    with pytest.raises(ImportError, match="pip install warp-lang"):
        rl.from_playground("PendulumSwingup", impl="warp")
    with pytest.raises(ValueError, match=r"impl must be one of \('jax', 'warp'\)"):
        rl.from_playground("PendulumSwingup", impl="cuda")
    with pytest.raises(ValueError, match="unknown Playground environment 'Nope'; allowed:.*"
                                         "PendulumSwingup"):
        rl.from_playground("Nope")


def test_a_misspelt_playground_name_gets_the_closest_names_first(monkeypatch):
    registry = pytest.importorskip("mujoco_playground").registry
    monkeypatch.setattr(registry, "load", lambda *a, **k: pytest.fail("loaded"))
    for wrong, meant in (("CartpoleSwingUp", "'CartpoleSwingup'"),
                         ("pendulumswingup", "'PendulumSwingup'"),
                         ("Cartpol", "'CartpoleSwingup' or 'CartpoleBalance'")):
        with pytest.raises(ValueError, match=rf"^unknown Playground environment '{wrong}'; "
                                             rf"did you mean {meant}\? allowed: \['Acrobot"):
            rl.from_playground(wrong)


def _run_quietly(code: str) -> str:
    """stdout and stderr of ``code`` in a fresh Python where NVIDIA Warp cannot be imported
    (as on a machine without warp-lang: MJX then prints that it failed to import)."""
    import subprocess

    out = subprocess.run([sys.executable, "-c", "import sys; sys.modules['warp'] = None; "
                          + code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout + out.stderr


def test_importing_jpgpe_prints_nothing():
    assert _run_quietly("import jpgpe, jpgpe.rl") == ""


def test_from_playground_drops_mjx_notice_that_warp_failed_to_import():
    pytest.importorskip("mujoco_playground")
    printed = _run_quietly("import jpgpe.rl; print('before'); "
                           "env = jpgpe.rl.from_playground('CartpoleBalance'); print('after')")
    assert printed == "before\nafter\n"


def test_building_the_mjx_pendulum_drops_the_notice_too():
    printed = _run_quietly("import jax.numpy as jnp; from jpgpe.tasks.pendulum import Pendulum; "
                           "print('before'); Pendulum(simulator='mjx', num_steps=2)"
                           ".rollout(jnp.zeros((1, 3))); print('after')")
    assert printed == "before\nafter\n"


def test_only_the_warp_notice_is_dropped(capsys, caplog):
    with caplog.at_level("DEBUG", logger="jpgpe"), imports.without_warp_notice():
        print("Failed to import warp: No module named 'warp'")
        print("something else")
        print("Failed to import mujoco_warp: No module named 'warp'")
    assert capsys.readouterr().out == "something else\n"
    assert [r.getMessage() for r in caplog.records] == [
        "Failed to import warp: No module named 'warp'",
        "Failed to import mujoco_warp: No module named 'warp'"]
