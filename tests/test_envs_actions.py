"""Bad actions (NaN, inf, wrong shape) are refused before the simulator sees them, by both env families."""

import re

import gymnasium as gym
import numpy as np
import pytest

import distracting_envs  # noqa: F401
from conftest import SMALL_RENDER
from distracting_envs.actions import check_action

BAD_VALUES = [np.nan, np.inf, -np.inf]


def _refused_and_untouched(env, physics_time, good_action):
    """Every bad action raises a clear ValueError, the simulation does not move, and a valid step still works."""
    shape = env.action_space.shape
    for value in BAD_VALUES:
        action = np.zeros(shape, np.float32)
        action[-1] = value
        before = physics_time()
        with pytest.raises(ValueError, match=r"NaN or inf .*finite values within the action space Box"):
            env.step(action)
        assert physics_time() == before
    expected = re.escape(f"shape (3,), expected shape {shape} for the action space Box")
    with pytest.raises(ValueError, match=expected):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="not an array of numbers"):
        env.step("left")
    obs, reward, terminated, truncated, _ = env.step(good_action)
    assert obs in env.observation_space and np.isfinite(reward) and physics_time() > before


def test_check_action_names_the_action_and_the_space():
    space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    with pytest.raises(ValueError, match=r"Action \[ 0\., nan\] contains NaN or inf \(at flat index 1\)") as error:
        check_action([0.0, float("nan")], space)
    assert "Box(-1.0, 1.0, (2,), float32)" in str(error.value)
    with pytest.raises(ValueError, match=r"shape \(2, 1\), expected shape \(2,\)"):
        check_action(np.zeros((2, 1)), space)
    checked = check_action(np.array([0.5, -2.0], np.float32), space)
    assert checked.dtype == np.float64 and checked.tolist() == [0.5, -2.0]


def test_dcs_refuses_bad_actions_and_stays_usable():
    env = gym.make("DCS/cheetah-run-dynamic-medium-v0", **SMALL_RENDER)
    env.reset(seed=0)
    physics = env.unwrapped.physics
    _refused_and_untouched(env, lambda: float(physics.data.time), env.action_space.sample())
    env.close()


def test_door_refuses_bad_actions_and_stays_usable():
    env = gym.make("Robosuite/door-panda-clean-pixels-v0", render_quality="fast", render_size=64, horizon=5)
    try:
        env.reset(seed=0)
        data = env.unwrapped.task.sim.data
        _refused_and_untouched(env, lambda: float(data.time), np.zeros(7, np.float32))
    finally:
        env.close()
