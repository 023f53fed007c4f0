"""Behaviour of DistractingControlEnv: API checks, seeding, static vs dynamic, lengths, action repeat."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import distracting_envs  # noqa: F401
from conftest import SMALL_RENDER
from distracting_envs.dcs.env import DistractingControlEnv, make_dm_env

CHECKED_IDS = [
    "DCS/cartpole-swingup-clean-v0",
    "DCS/walker-walk-static-background-easy-v0",
    "DCS/finger-spin-dynamic-camera-medium-v0",
    "DCS/reacher-easy-dynamic-color-hard-v0",
    "DCS/cheetah-run-static-medium-v0",
    "DCS/ball_in_cup-catch-dynamic-hard-v0",
]


def _rollout(env, seed, steps, actions_seed=0):
    obs, info = env.reset(seed=seed)
    frames, infos = [obs], [info]
    rng = np.random.default_rng(actions_seed)
    for _ in range(steps):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        frames.append(obs)
        infos.append(info)
    return np.array(frames), infos


@pytest.mark.parametrize("env_id", CHECKED_IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    env = gym.make(env_id, **SMALL_RENDER, render_mode="rgb_array")
    gym_check_env(env.unwrapped, skip_render_check=False)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_observation_space_and_default_pipeline():
    env = gym.make("DCS/cheetah-run-clean-v0")
    unwrapped = env.unwrapped
    assert env.observation_space == gym.spaces.Box(0, 255, (100, 100, 3), np.uint8)
    assert (unwrapped.render_height, unwrapped.render_width) == (240, 320)  # the paper's render, then resized
    assert unwrapped.metadata["render_fps"] == 25  # 1 / (0.01 s * 4)
    env.close()
    fast = gym.make("DCS/cheetah-run-clean-v0", render_quality="fast")
    assert (fast.unwrapped.render_height, fast.unwrapped.render_width) == (100, 133)  # same 3:4 view, fewer pixels
    fast.close()
    direct = gym.make("DCS/cartpole-swingup-clean-v0", height=48, width=48, render_height=48, render_width=48)
    obs, _ = direct.reset(seed=0)
    assert obs.shape == (48, 48, 3) and direct.unwrapped.metadata["render_fps"] == 12.5
    direct.close()


def test_same_seed_same_frames_and_different_seed_different_distraction():
    env = gym.make("DCS/cheetah-run-dynamic-medium-v0", **SMALL_RENDER)
    frames_a, infos_a = _rollout(env, seed=3, steps=4)
    frames_b, infos_b = _rollout(env, seed=3, steps=4)
    frames_c, infos_c = _rollout(env, seed=4, steps=4)
    env.close()
    np.testing.assert_array_equal(frames_a, frames_b)
    np.testing.assert_array_equal(infos_a[-1]["camera_pose"], infos_b[-1]["camera_pose"])
    assert not np.array_equal(frames_a, frames_c)
    assert not np.allclose(infos_a[0]["camera_pose"], infos_c[0]["camera_pose"])
    assert not np.allclose(infos_a[0]["color_offset"], infos_c[0]["color_offset"])


def test_seeding_is_independent_of_history():
    first = gym.make("DCS/walker-walk-dynamic-medium-v0", **SMALL_RENDER)
    _rollout(first, seed=0, steps=3)
    frames_after_history, _ = _rollout(first, seed=9, steps=2)
    first.close()
    fresh = gym.make("DCS/walker-walk-dynamic-medium-v0", **SMALL_RENDER)
    frames_fresh, _ = _rollout(fresh, seed=9, steps=2)
    fresh.close()
    np.testing.assert_array_equal(frames_after_history, frames_fresh)


def test_static_distractions_are_constant_within_an_episode_and_change_across_episodes():
    env = gym.make("DCS/cheetah-run-static-medium-v0", **SMALL_RENDER)
    _, infos = _rollout(env, seed=1, steps=5)
    for info in infos[1:]:
        # The pose is kept relative to the tracked body, the colors and the frame exactly.
        np.testing.assert_allclose(info["camera_pose"], infos[0]["camera_pose"], atol=1e-5)
        np.testing.assert_array_equal(info["color_offset"], infos[0]["color_offset"])
        assert (info["background_video"], info["background_frame"]) == (
            infos[0]["background_video"],
            infos[0]["background_frame"],
        )
    _, next_info = env.reset()
    assert not np.allclose(next_info["camera_pose"], infos[0]["camera_pose"])
    assert not np.allclose(next_info["color_offset"], infos[0]["color_offset"])
    env.close()


def test_dynamic_distractions_change_every_step():
    env = gym.make("DCS/cheetah-run-dynamic-medium-v0", **SMALL_RENDER)
    _, infos = _rollout(env, seed=2, steps=4)
    env.close()
    for before, after in zip(infos, infos[1:]):
        assert not np.allclose(before["camera_pose"], after["camera_pose"])
        assert not np.allclose(before["color_offset"], after["color_offset"])
        # 4 physics steps per agent step: the video moves 4 frames (fewer only when it turns at an end).
        assert before["background_frame"] != after["background_frame"] or after["background_frame"] in (0,)


def test_background_moves_one_video_frame_per_physics_step(davis_folder):
    env = gym.make(
        "DCS/cartpole-swingup-dynamic-background-easy-v0",
        **SMALL_RENDER,
        background_dataset_path=davis_folder,
        action_repeat=1,
    )
    _, info = env.reset(seed=0)
    frames = [info["background_frame"]]
    for _ in range(12):
        frames.append(env.step(env.action_space.sample())[-1]["background_frame"])
    env.close()
    steps = np.diff(frames)
    assert set(np.abs(steps)) <= {0, 1}
    # Ping-pong over 6 frames: the upper end (5) is shown twice in a row, frame 0 once.
    for a, b in zip(frames, frames[1:]):
        if a == b:
            assert a == 5
    assert 5 in frames and 0 in frames


def test_episode_length_and_truncation():
    env = gym.make("DCS/cartpole-swingup-clean-v0", **SMALL_RENDER)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
    assert (steps, terminated, truncated) == (125, False, True)  # 1000 physics steps / action repeat 8
    assert info["physics_steps"] == 1000
    env.close()


def test_episode_length_not_a_multiple_of_action_repeat_ends_exactly():
    env = gym.make("DCS/cheetah-run-clean-v0", **SMALL_RENDER, episode_length=10)
    env.reset(seed=0)
    results = [env.step(env.action_space.sample()) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True]
    assert results[-1][4]["physics_steps"] == 10
    env.close()


def test_action_repeat_sums_rewards():
    repeated = gym.make("DCS/cheetah-run-clean-v0", **SMALL_RENDER, action_repeat=4)
    single = gym.make("DCS/cheetah-run-clean-v0", **SMALL_RENDER, action_repeat=1)
    repeated.reset(seed=5)
    single.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(3):
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        total = sum(single.step(action)[1] for _ in range(4))
        assert repeated.step(action)[1] == pytest.approx(total, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(repeated.unwrapped.physics.data.qpos, single.unwrapped.physics.data.qpos)
    repeated.close()
    single.close()


def test_render_returns_current_frame_and_close_is_idempotent():
    env = gym.make("DCS/finger-spin-clean-v0", **SMALL_RENDER, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (40, 53, 3) and frame.dtype == np.uint8
    assert frame is not env.render()
    env.close()
    env.close()


def test_physics_is_the_dm_control_physics():
    from dm_control.mujoco.engine import Physics

    env = gym.make("DCS/reacher-easy-clean-v0", **SMALL_RENDER)
    assert isinstance(env.unwrapped.physics, Physics)
    env.close()


def test_task_state_is_the_suites_state_observation_of_the_current_step():
    env = gym.make("DCS/cartpole-swingup-dynamic-medium-v0", **SMALL_RENDER)
    env.reset(seed=3)
    for _ in range(3):
        env.step(env.action_space.sample())
    state = env.unwrapped.task_state()
    qpos, qvel = env.unwrapped.physics.data.qpos, env.unwrapped.physics.data.qvel
    assert sorted(state) == ["position", "velocity"]
    np.testing.assert_allclose(state["position"], [qpos[0], np.cos(qpos[1]), np.sin(qpos[1])])
    np.testing.assert_allclose(state["velocity"], qvel)
    env.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"distractions": ("fog",), "difficulty": "easy"}, "Unknown distraction"),
        ({"distractions": ("color",)}, "difficulty"),
        ({"distractions": ("color",), "difficulty": "extreme"}, "Unknown difficulty"),
        ({"split": "test"}, "Unknown split"),
        ({"render_quality": "ultra"}, "render_quality"),
        ({"action_repeat": 0}, "action_repeat"),
        ({"distractions": ("background",), "difficulty": "easy", "background_videos": 99}, "background_videos"),
        (
            {
                "distractions": ("background",),
                "difficulty": "easy",
                "background_videos": ["bear", "boat", "bus", "drone"],
            },
            "procedural",
        ),
    ],
)
def test_bad_constructor_input_gives_a_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DistractingControlEnv("cheetah", "run", **kwargs)


def test_unknown_task_names_the_available_ones():
    with pytest.raises(ValueError, match="cheetah-run"):
        DistractingControlEnv("cheetah", "fly")


def test_any_suite_task_and_background_limit():
    from distracting_envs import make_dcs_env

    env = make_dcs_env("hopper", "stand", distractions=("color", "camera"), difficulty="easy", **SMALL_RENDER)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (40, 40, 3) and env.action_repeat == 1
    env.close()
    fish = make_dcs_env("fish", "swim", distractions=("background",), difficulty="easy", **SMALL_RENDER)
    with pytest.raises(ValueError, match="skybox"):
        fish.reset(seed=0)
    fish.close()


def test_dm_env_twin_works_under_shimmy():
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    dm = make_dm_env("cartpole", "swingup", ("background", "color"), "easy", dynamic=True, height=36, width=36, seed=0)
    env = DmControlCompatibilityV0(dm)
    obs, _ = env.reset(seed=0)
    assert obs["pixels"].shape == (36, 36, 3)
    first = obs["pixels"]
    obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert not terminated and not truncated and np.isfinite(reward)
    assert not np.array_equal(first, obs["pixels"])  # dynamic background and colors moved
    env.close()


def test_headless_import_with_mujoco_gl_unset():
    code = (
        "import os; import gymnasium as gym; import distracting_envs; "
        "assert os.environ['MUJOCO_GL'] == 'egl'; "
        "env = gym.make('DCS/cartpole-swingup-static-color-easy-v0', height=36, width=36, render_quality='fast'); "
        "obs, _ = env.reset(seed=0); assert obs.shape == (36, 36, 3) and obs.std() > 0; env.close(); print('ok')"
    )
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ok")


def _make_small_cartpole():
    # Worker processes unpickle this function by importing this module, which imports distracting_envs.
    return gym.make("DCS/cartpole-swingup-dynamic-color-easy-v0", **SMALL_RENDER)


def test_subprocess_vector_env_steps():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([_make_small_cartpole, _make_small_cartpole])
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (2, 40, 40, 3)
    assert not np.array_equal(obs[0], obs[1])  # different seeds per worker, different colors
    for _ in range(3):
        obs, rewards, dones, infos = venv.step(np.zeros((2, 1), np.float32))
    assert obs.shape == (2, 40, 40, 3) and rewards.shape == (2,) and "color_offset" in infos[0]
    venv.close()


def test_a_closed_env_says_so_and_a_camera_it_does_not_have_is_refused_at_make():
    import gymnasium as gym
    import pytest

    env = gym.make("DCS/cartpole-swingup-clean-v0", height=16, width=16, render_height=16, render_width=16)
    env.reset(seed=0)
    env.close()
    for call in (lambda: env.reset(seed=1), lambda: env.step(env.action_space.sample())):
        with pytest.raises(RuntimeError, match="The environment is closed."):
            call()
    with pytest.raises(ValueError, match=r"camera_id=99: cartpole-swingup has \d+ cameras"):
        gym.make("DCS/cartpole-swingup-clean-v0", camera_id=99)
