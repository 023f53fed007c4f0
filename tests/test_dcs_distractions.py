"""Each distraction alone, on real dm_control physics: the suite's numbers and mechanics (mostly without rendering)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from dm_control import suite

from conftest import SMALL_RENDER
from distracting_envs.dcs import difficulty as table
from distracting_envs.dcs.background import BackgroundDistraction
from distracting_envs.dcs.background_sources import ProceduralVideoSource
from distracting_envs.dcs.camera import (
    CameraDistraction,
    cartesian_to_spherical,
    look_at_rotation,
    spherical_to_cartesian,
)
from distracting_envs.dcs.color import ColorDistraction
from distracting_envs.dcs.difficulty import CameraSettings

SIX = [
    ("cheetah", "run"),
    ("walker", "walk"),
    ("cartpole", "swingup"),
    ("reacher", "easy"),
    ("finger", "spin"),
    ("ball_in_cup", "catch"),
]


def test_difficulty_table_matches_the_suite_formulas():
    for name, s in (("easy", 0.1), ("medium", 0.2), ("hard", 0.3)):
        cam = table.camera_settings(name, dynamic=True)
        assert cam.horizontal_delta == pytest.approx(math.pi / 2 * s)
        assert cam.roll_delta == pytest.approx(math.pi / 2 * s)
        assert (cam.max_zoom_in_percent, cam.max_zoom_out_percent) == pytest.approx((0.5 * s, 1.5 * s))
        assert (cam.vel_std, cam.max_vel) == pytest.approx((0.1 * s, 0.4 * s))
        assert (cam.roll_std, cam.max_roll_vel) == pytest.approx((math.pi / 300 * s, math.pi / 50 * s))
        static = table.camera_settings(name, dynamic=False)
        assert (static.vel_std, static.max_vel, static.roll_std, static.max_roll_vel) == (0, 0, 0, 0)
        assert table.color_settings(name, True).max_delta == pytest.approx(s)
        assert table.color_settings(name, True).step_std == pytest.approx(0.03 * s)
        assert table.color_settings(name, False).step_std == 0
    assert [table.num_videos(d) for d in table.DIFFICULTIES] == [4, 8, None]


@pytest.mark.parametrize(
    "difficulty, split, expected",
    [
        ("easy", "train", ["bear", "bmx-bumps", "boat", "boxing-fisheye"]),
        (
            "medium",
            "validation",
            ["bike-packing", "blackswan", "bmx-trees", "breakdance", "camel", "car-roundabout", "car-shadow", "cows"],
        ),
    ],
)
def test_video_counts_are_the_first_n_of_the_split(difficulty, split, expected, davis_folder):
    env = gym.make(
        f"DCS/cheetah-run-static-background-{difficulty}-v0",
        **SMALL_RENDER,
        split=split,
        background_dataset_path=davis_folder,
    )
    assert env.unwrapped._distractions["background"].video_names == expected
    env.close()


def test_hard_uses_every_video_of_the_split():
    for split, count in (("train", 60), ("validation", 30)):
        env = gym.make("DCS/walker-walk-dynamic-hard-v0", **SMALL_RENDER, split=split)
        assert len(env.unwrapped._distractions["background"].video_names) == count
        env.close()
    two = gym.make("DCS/walker-walk-dynamic-hard-v0", **SMALL_RENDER, background_videos=2)
    assert two.unwrapped._distractions["background"].video_names == ["procedural-train-00", "procedural-train-01"]
    two.close()


def test_cheetah_camera_ranges_as_instantiated_by_the_suite():
    # Figures measured on the PyPI suite (dcs-reference.md, section 2.3): cheetah, camera 0, trackcom.
    env = suite.load("cheetah", "run")
    env.reset()
    camera = CameraDistraction(table.camera_settings("medium", dynamic=False))
    camera.reset(env.physics)
    np.testing.assert_allclose(camera.ranges["theta_h"], (-1.8975, -1.2692), atol=2e-4)
    np.testing.assert_allclose(camera.ranges["theta_v"], (1.2070, 1.5708), atol=2e-4)
    np.testing.assert_allclose(camera.ranges["r"], (2.7035, 3.9051), atol=2e-4)
    np.testing.assert_allclose(camera.ranges["roll"], (-0.3142, 0.3142), atol=2e-4)
    env.physics.forward()  # MuJoCo puts the camera back where the model has it
    hard = CameraDistraction(table.camera_settings("hard", dynamic=False))
    hard.reset(env.physics)
    np.testing.assert_allclose(hard.ranges["theta_h"], (-2.0546, -1.1121), atol=2e-4)
    np.testing.assert_allclose(hard.ranges["r"], (2.5533, 4.3557), atol=2e-4)


@pytest.mark.parametrize("domain, task", SIX)
def test_zero_range_camera_reproduces_the_original_camera(domain, task):
    env = suite.load(domain, task)
    env.reset()
    physics = env.physics
    position, orientation = physics.data.cam_xpos[0].copy(), physics.data.cam_xmat[0].copy()
    camera = CameraDistraction(CameraSettings(0, 0, 0, 0, 0), limit_to_upper_quadrant=domain != "reacher")
    camera.reset(physics)
    np.testing.assert_allclose(physics.data.cam_xpos[0], position, atol=1e-9)
    np.testing.assert_allclose(physics.data.cam_xmat[0], orientation, atol=1e-9)


def test_spherical_round_trip_and_look_at():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = rng.normal(size=3)
        np.testing.assert_allclose(spherical_to_cartesian(*cartesian_to_spherical(p)), p, atol=1e-12)
        for upper in (True, False):
            rotation = look_at_rotation(p, upper)
            np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
            np.testing.assert_allclose(-rotation[:, 2], p / np.linalg.norm(p), atol=1e-12)


def test_dynamic_camera_stays_in_range_and_respects_speed():
    env = suite.load("cheetah", "run")
    env.reset()
    settings = table.camera_settings("hard", dynamic=True)
    camera = CameraDistraction(settings)
    camera.random = np.random.RandomState(0)
    camera.reset(env.physics)
    previous = spherical_to_cartesian(*camera.pose[:3])
    max_step = settings.max_vel * camera._vel_scaling
    for _ in range(200):
        env.step(np.zeros(6))
        camera.step(env.physics)
        for key, value in zip(("r", "theta_h", "theta_v", "roll"), camera.pose):
            low, high = camera.ranges[key]
            assert low - 1e-9 <= value <= high + 1e-9
        current = spherical_to_cartesian(*camera.pose[:3])
        assert np.linalg.norm(current - previous) <= max_step + 1e-9
        previous = current
    assert abs(camera.roll_velocity) <= settings.max_roll_vel + 1e-12


def test_color_walk_stays_within_bounds_of_every_material():
    env = suite.load("cheetah", "run")
    env.reset()
    original = env.physics.model.mat_rgba.copy()
    color = ColorDistraction(table.color_settings("medium", dynamic=True))
    color.random = np.random.RandomState(0)
    color.reset(env.physics)
    assert env.physics.model.nmat == 13  # every material, the floor's 'grid' included
    low = np.clip(original[:, :3] - 0.2, 0, 1)
    high = np.clip(original[:, :3] + 0.2, 0, 1)
    for _ in range(100):
        color.step(env.physics)
        rgb = env.physics.model.mat_rgba[:, :3]
        assert np.all(rgb >= low - 1e-12) and np.all(rgb <= high + 1e-12)
    np.testing.assert_array_equal(env.physics.model.mat_rgba[:, 3], original[:, 3])  # alpha untouched
    assert np.abs(env.physics.model.mat_rgba[:, :3] - original[:, :3]).max() > 0.01


def test_background_ping_pong_and_texture_layout():
    env = suite.load("cartpole", "swingup")
    env.reset()
    source = ProceduralVideoSource(base_size=32)
    background = BackgroundDistraction(
        source, ["procedural-train-00"], dynamic=True, ground_plane_alpha=0.3, texture_size=32
    )
    background.defer_upload = True  # no GL needed for the indexing
    background.random = np.random.RandomState(0)
    background.reset(env.physics)
    n = len(source.load("procedural-train-00", 32))
    background.frame_index, background.direction = n - 3, 1
    seen = []
    for _ in range(n + 4):
        background.step(env.physics)
        seen.append(background.frame_index)
    assert seen[:5] == [n - 2, n - 1, n - 1, n - 2, n - 3]  # the last frame twice at the upper turn
    background.frame_index, background.direction = 2, -1
    seen = [background.step(env.physics) or background.frame_index for _ in range(4)]
    assert seen == [1, 0, 1, 2]  # frame 0 once at the lower turn
    assert env.physics.named.model.mat_rgba["grid", 3] == pytest.approx(0.3)
    # The skybox becomes one square image (MuJoCo then repeats it on all six faces).
    model = env.physics.model
    background.sync(env.physics)
    assert (model.tex_width[0], model.tex_height[0]) == (32, 32)
    frame = source.load("procedural-train-00", 32)[background.frame_index]
    np.testing.assert_array_equal(model.tex_data[model.tex_adr[0] : model.tex_adr[0] + 32 * 32 * 3], frame.ravel())


def test_ground_plane_alpha_per_domain():
    for domain, task, alpha in (("reacher", "easy", 0.0), ("walker", "walk", 1.0), ("finger", "spin", 0.3)):
        env = gym.make(f"DCS/{domain}-{task}-static-background-easy-v0", **SMALL_RENDER)
        env.reset(seed=0)
        assert env.unwrapped.physics.named.model.mat_rgba["grid", 3] == pytest.approx(alpha)
        env.close()


def test_background_is_visible_in_the_sky():
    clean = gym.make("DCS/cartpole-swingup-clean-v0", **SMALL_RENDER)
    distracted = gym.make("DCS/cartpole-swingup-static-background-easy-v0", **SMALL_RENDER)
    a, _ = clean.reset(seed=0)
    b, _ = distracted.reset(seed=0)
    clean.close()
    distracted.close()
    # Same physics seed; only the sky (top rows) changes.
    assert np.abs(a[:8].astype(int) - b[:8].astype(int)).mean() > 10
