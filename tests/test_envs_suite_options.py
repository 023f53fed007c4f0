"""The Distracting Control Suite's own ``suite.load`` options, as gym.make kwargs and in make_dcs_env / make_dm_env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import distracting_envs  # noqa: F401
from conftest import SMALL_RENDER
from distracting_envs import make_dcs_env, make_dm_env
from distracting_envs.dcs.videos import TRAIN_VIDEOS, VALIDATION_VIDEOS

# ---------------------------------------------------------------------------------------------- pixels_only=False


def test_pixels_and_state_together():
    env = gym.make("DCS/walker-walk-static-color-easy-v0", pixels_only=False, **SMALL_RENDER)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Dict) and set(space) == {"pixels", "orientations", "height", "velocity"}
    assert space["pixels"].shape == (40, 40, 3) and space["height"].shape == ()  # dm_control's own shapes
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    unwrapped = env.unwrapped
    expected = unwrapped._base.task.get_observation(unwrapped.physics)
    for key in ("orientations", "height", "velocity"):
        np.testing.assert_array_equal(obs[key], expected[key])
    gym_check_env(unwrapped)
    env.close()
    dm = make_dm_env("cartpole", "swingup", (), None, pixels_only=False, height=24, width=24, seed=0)
    assert set(dm.reset().observation) == {"position", "velocity", "pixels"}


# ---------------------------------------------------------------------------------------------- dm_control options


def test_task_kwargs_reach_the_task_and_bad_ones_are_named():
    # cartpole: 0.01 s control steps, 8 per agent step; a 0.2 s time limit ends the episode after 20 physics steps.
    env = gym.make("DCS/cartpole-swingup-clean-v0", task_kwargs={"time_limit": 0.2}, **SMALL_RENDER)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.close()
    with pytest.raises(ValueError, match=r"task_kwargs \['time_limt'\] are not options .*accepted: random, time_limit"):
        make_dcs_env("cartpole", "swingup", task_kwargs={"time_limt": 1})
    with pytest.raises(ValueError, match=r"reset\(seed=\.\.\.\) seeds the task"):
        make_dcs_env("cartpole", "swingup", task_kwargs={"random": 1})
    with pytest.raises(ValueError, match="either seed= or task_kwargs"):
        make_dm_env("cartpole", "swingup", (), None, seed=0, task_kwargs={"random": 1})
    first = [
        make_dm_env("cartpole", "swingup", (), None, pixels=False, task_kwargs={"random": 5}).reset() for _ in range(2)
    ]
    np.testing.assert_array_equal(first[0].observation["position"], first[1].observation["position"])


def test_environment_kwargs_reach_the_environment_and_bad_ones_are_named():
    env = make_dcs_env(
        "cartpole", "swingup", pixels_only=False, environment_kwargs={"flat_observation": True}, **SMALL_RENDER
    )
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"observations", "pixels"} and obs["observations"].shape == (5,)
    env.close()
    with pytest.raises(ValueError, match=r"environment_kwargs \['substeps'\] .*accepted: .*n_sub_steps"):
        make_dcs_env("cartpole", "swingup", environment_kwargs={"substeps": 2})
    with pytest.raises(ValueError, match="walker-walk refused .*control_timestep"):
        make_dcs_env("walker", "walk", environment_kwargs={"control_timestep": 0.01})


def test_visualize_reward_colors_the_agent_by_the_reward():
    colors = {}
    for visualize in (False, True):
        env = make_dcs_env("cartpole", "balance", action_repeat=1, visualize_reward=visualize, **SMALL_RENDER)
        env.reset(seed=0)
        _, reward, *_ = env.step(np.zeros(1, np.float32))
        rgba = env.physics.named.model.mat_rgba
        colors[visualize] = rgba["self"].copy()
        blend = np.clip(reward, 0, 1) ** 4  # dm_control's reward coloring
        expected = blend * rgba["self_highlight"] + (1 - blend) * rgba["self_default"]
        env.close()
    np.testing.assert_allclose(colors[True], expected, atol=1e-6)
    assert reward > 0.9 and not np.allclose(colors[True], colors[False])


# ---------------------------------------------------------------------------------------------- background


def _sky(env) -> np.ndarray:
    model, size = env.physics.model, env.unwrapped._distractions["background"].texture_size
    adr = model.tex_adr[0]
    return model.tex_data[adr : adr + size * size * 3].reshape(size, size, 3).astype(np.float64)


def test_video_alpha_blends_the_video_with_the_task_sky(davis_folder):
    skies = {}
    for alpha in (0.0, 0.5, 1.0):
        env = make_dcs_env(
            "cartpole",
            "swingup",
            ("background",),
            "easy",
            background_dataset_path=davis_folder,
            video_alpha=alpha,
            **SMALL_RENDER,
        )
        env.reset(seed=0)
        skies[alpha] = _sky(env)
        env.reset(seed=1)  # another video: the blend is with the task's sky, not with the previous frame
        if alpha == 0.0:
            np.testing.assert_array_equal(_sky(env), skies[0.0])
        env.close()
    assert np.abs(skies[0.0] - skies[1.0]).mean() > 10  # the sky and the video differ
    np.testing.assert_allclose(skies[0.5], (skies[0.0] + skies[1.0]) / 2, atol=1.0)  # linear, truncated
    with pytest.raises(ValueError, match=r"video_alpha must be in \[0, 1\]"):
        make_dcs_env("cartpole", "swingup", ("background",), "easy", video_alpha=1.5)


def test_explicit_video_list_keeps_the_difficulty_first_n(davis_folder):
    def videos(difficulty, names, **kwargs):
        env = make_dcs_env(
            "cartpole",
            "swingup",
            ("background",),
            difficulty,
            background_dataset_path=davis_folder,
            background_videos=names,
            **SMALL_RENDER,
            **kwargs,
        )
        names = env.unwrapped._distractions["background"].video_names
        env.close()
        return names

    five = list(TRAIN_VIDEOS[2:7])
    assert videos("easy", five) == five[:4]  # as the suite: video_paths[:num_videos]
    assert videos("hard", five[:2]) == five[:2]  # hard uses every video of the list
    with pytest.raises(ValueError, match=r"lists 2 video\(s\), but difficulty 'easy' uses the first 4"):
        videos("easy", five[:2])
    assert videos("hard", five, background_kwargs={"num_videos": 3}) == five[:3]


def test_background_kwargs_override_the_difficulty(davis_folder):
    env = gym.make(
        "DCS/cartpole-swingup-dynamic-medium-v0",
        background_dataset_path=davis_folder,
        **SMALL_RENDER,
        background_kwargs={"dataset_videos": "val", "num_videos": 2, "ground_plane_alpha": 0.7, "dynamic": False},
    )
    background = env.unwrapped._distractions["background"]
    assert background.video_names == list(VALIDATION_VIDEOS[:2])
    _, info = env.reset(seed=0)
    frames = [env.step(env.action_space.sample())[-1]["background_frame"] for _ in range(3)]
    assert frames == [info["background_frame"]] * 3  # the background is static, the camera still moves
    assert env.unwrapped.physics.named.model.mat_rgba["grid", 3] == pytest.approx(0.7)
    env.close()
    with pytest.raises(ValueError, match="background_kwargs\\['seed'\\] is not accepted: seeds come from reset"):
        make_dcs_env("cartpole", "swingup", ("background",), "easy", background_kwargs={"seed": 1})


# ---------------------------------------------------------------------------------------------- camera and color


def test_camera_and_color_kwargs_override_the_difficulty():
    env = gym.make(
        "DCS/cheetah-run-dynamic-medium-v0",
        **SMALL_RENDER,
        camera_kwargs={"max_vel": 0.0, "vel_std": 0.0, "max_roll_vel": 0.0, "roll_std": 0.0},
        color_kwargs={"max_delta": 0.0},
    )
    _, info = env.reset(seed=0)
    _, _, _, _, later = env.step(env.action_space.sample())
    np.testing.assert_array_equal(later["camera_pose"], info["camera_pose"])  # no camera velocity: static
    assert not np.any(info["color_offset"]) and not np.any(later["color_offset"])  # no color range
    assert env.unwrapped._distractions["camera"].settings.horizontal_delta == pytest.approx(np.pi / 2 * 0.2)
    env.close()


CAMERA = {
    "horizontal_delta": 0.1,
    "vertical_delta": 0.1,
    "max_zoom_in_percent": 0.0,
    "max_zoom_out_percent": 0.0,
    "roll_delta": 0.0,
}


def test_settings_given_in_full_need_no_difficulty():
    env = make_dcs_env(
        "cartpole",
        "swingup",
        ("camera", "color"),
        None,
        camera_kwargs=CAMERA,
        color_kwargs={"max_delta": 0.05},
        **SMALL_RENDER,
    )
    _, info = env.reset(seed=0)
    assert 0 < np.abs(info["color_offset"]).max() <= 0.05 and info["camera_pose"][3] == 0.0
    env.close()


@pytest.mark.parametrize(
    "difficulty, kwargs, message",
    [
        (None, {"camera_kwargs": {"roll_delta": 0.1}}, "Without a difficulty, camera_kwargs must give horizontal"),
        (None, {"color_kwargs": None}, r"unless their settings are given \(color_kwargs\)"),
        ("easy", {"camera_kwargs": {"camera_id": 1}}, r"camera_kwargs\['camera_id'\] is not accepted: .*camera_id="),
        ("easy", {"color_kwargs": {"max_detla": 0.1}}, "Unknown color_kwargs key .max_detla.; accepted: max_delta"),
        ("easy", {"color_kwargs": {"max_delta": -1}}, r"color_kwargs\['max_delta'\] must be a finite number >= 0"),
        ("easy", {"background_kwargs": {"num_videos": 2}}, "background_kwargs given, but the distraction is not on"),
    ],
)
def test_bad_distraction_settings_are_named(difficulty, kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_dcs_env(
            "cartpole",
            "swingup",
            ("camera", "color"),
            difficulty,
            **{"camera_kwargs": CAMERA, "color_kwargs": {"max_delta": 0.1}, **kwargs},
        )


# ---------------------------------------------------------------------------------------------- quadruped


def test_quadruped_renders_camera_2_as_in_the_suite():
    size = {"height": 32, "width": 32, "render_height": 32, "render_width": 32, "render_quality": "fast"}
    env = make_dcs_env("quadruped", "walk", **size)
    obs, _ = env.reset(seed=0)
    assert env.camera_id == 2
    np.testing.assert_array_equal(obs, env.physics.render(32, 32, camera_id=2))
    assert not np.array_equal(obs, env.physics.render(32, 32, camera_id=0))
    env.close()
    dm = make_dm_env("quadruped", "walk", ("camera",), "easy", height=32, width=32, seed=0)
    pixels = dm.reset().observation["pixels"]
    np.testing.assert_array_equal(pixels, dm.physics.render(32, 32, camera_id=2))
