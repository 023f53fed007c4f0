"""Gymnasium's ClipAction rule in both env families: finite out-of-range actions are clipped to the action space;
NaN, inf and a wrong shape are refused before the simulator sees them, with an error that states the same rule."""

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
        with pytest.raises(ValueError, match=r"NaN or inf .*finite values of shape .*, clipped to the action space"):
            env.step(action)
        assert physics_time() == before
    expected = re.escape(f"has shape (3,); accepted: finite values of shape {shape}, clipped to the action space Box")
    with pytest.raises(ValueError, match=expected):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="not an array of numbers"):
        env.step("left")
    with pytest.raises(ValueError, match=r"step\(\) needs an action; got None; accepted: finite values of shape"):
        env.step(None)  # numpy reads None as a NaN of shape ()
    obs, reward, terminated, truncated, _ = env.step(good_action)
    assert obs in env.observation_space and np.isfinite(reward) and physics_time() > before


def test_check_action_names_the_action_and_the_space():
    space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    with pytest.raises(ValueError, match=r"Action \[ 0\., nan\] contains NaN or inf \(at flat index 1\)") as error:
        check_action([0.0, float("nan")], space)
    assert "Box(-1.0, 1.0, (2,), float32)" in str(error.value)
    assert "accepted: finite values of shape (2,), clipped to the action space Box(-1.0, 1.0, (2,), float32)" in str(
        error.value
    )
    with pytest.raises(ValueError, match=r"shape \(2, 1\); accepted: finite values of shape \(2,\)"):
        check_action(np.zeros((2, 1)), space)
    checked = check_action(np.array([0.5, -2.0], np.float32), space)
    assert checked.dtype == np.float64 and checked.tolist() == [0.5, -1.0]


def _same_step_as_the_bound(make, out_of_range, bound):
    """From the same seed, a step with ``out_of_range`` gives exactly the observation and reward of ``bound``."""
    results = []
    for action in (out_of_range, bound):
        env = make()
        try:
            env.reset(seed=3)
            obs, reward, *_ = env.step(action)
            results.append((obs, reward))
        finally:
            env.close()
    (obs_out, reward_out), (obs_bound, reward_bound) = results
    assert np.array_equal(obs_out, obs_bound) and reward_out == pytest.approx(reward_bound, abs=1e-12)


def test_dcs_clips_out_of_range_actions_to_the_bounds():
    def make():
        return gym.make("DCS/cartpole-swingup-clean-v0", **SMALL_RENDER)

    _same_step_as_the_bound(make, np.array([5.0], np.float32), np.array([1.0], np.float32))


def test_door_clips_out_of_range_actions_to_the_bounds():
    def make():
        return gym.make("Robosuite/door-panda-clean-pixels-v0", render_quality="fast", render_size=32, horizon=5)

    out_of_range = np.array([5.0, -3.0, 0.0, 0.0, 0.0, 2.0, -7.0], np.float32)
    _same_step_as_the_bound(make, out_of_range, np.clip(out_of_range, -1.0, 1.0))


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
