"""The Robosuite door environments: IDs, arguments, distractions, seeding, episodes, checkers and vector envs.

The distraction modules are tested on a tiny MuJoCo model (no robosuite, no rendering). Tests that build a robosuite
simulation cost about 2 s per environment and 0.05-0.1 s per rendered step on a CPU; only one of them (a short
episode in the fast render mode) runs in the default suite, the others are marked ``slow``.
"""

from __future__ import annotations

import inspect

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from robosuite.utils.mjcf_utils import IMAGE_CONVENTION_MAPPING  # noqa: E402

import distracting_envs
from distracting_envs.registry import door_envs
from distracting_envs.robosuite.camera import CameraDistraction
from distracting_envs.robosuite.color import ColorDistraction
from distracting_envs.robosuite.distractions import StaticDistractions

# The door module first: it quiets robosuite's import-time log before robosuite is imported.
from distracting_envs.robosuite.door import RobosuiteDoorEnv, resolve_crop_box, resolve_robot  # noqa: E402, I001
from distracting_envs.robosuite.lighting import LightingDistraction
from distracting_envs.robosuite.settings import DOOR_CROP_BOX, DOOR_HORIZON, IMAGE_KEY, PROPRIO_KEY

# ---------------------------------------------------------------------------------------------- the ID table


def test_twelve_door_ids_with_their_settings():
    entries = {e.id: e.kwargs for e in door_envs()}
    assert len(entries) == 12
    assert set(distracting_envs.list_ids()) >= set(entries)
    assert entries["Robosuite/door-jaco-color-lighting-camera-pixels-v0"] == {
        "robot": "Jaco",
        "randomize_color_lighting": True,
        "randomize_camera": True,
        "pixels_only": True,
    }
    assert entries["Robosuite/door-panda-clean-v0"] == {
        "robot": "Panda",
        "randomize_color_lighting": False,
        "randomize_camera": False,
        "pixels_only": False,
    }
    for env_id in entries:
        assert gym.spec(env_id).entry_point == "distracting_envs.robosuite.door:make_door_env"


# ---------------------------------------------------------------------------------------------- arguments


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"robot": "Sawyer"}, "'Panda', 'Jaco'"),
        ({"render_quality": "ultra"}, "default, fast"),
        ({"crop_box": (200, 0, 128, 128)}, "does not fit"),
        ({"crop_box": (0, 0, 128)}, "four ints"),
        ({"horizon": 0}, "positive int"),
        ({"proprio": "all"}, "core, full"),
        ({"render_mode": "human"}, "rgb_array"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RobosuiteDoorEnv(**kwargs)


def test_robot_names_and_default_geometry():
    assert resolve_robot("panda") == resolve_robot("Panda") == "Panda"
    assert resolve_robot("JACO") == "Jaco"
    # The paper's 500-step episodes, the 128 centre of CoRe's 144 box (upright rows 40:184, cols 32:176).
    assert inspect.signature(RobosuiteDoorEnv).parameters["horizon"].default == DOOR_HORIZON == 500
    assert resolve_crop_box(None, 256) == DOOR_CROP_BOX == (48, 40, 128, 128)
    assert resolve_crop_box(None, 128) == (24, 20, 64, 64)
    assert resolve_crop_box((0, 0, 256, 256), 256) == (0, 0, 256, 256)


# ---------------------------------------------------------------------------------------------- distractions alone

_TINY_XML = """
<mujoco>
  <asset>
    <texture name="board" type="2d" builtin="checker" width="32" height="32" rgb1="0.1 0.2 0.3" rgb2="0.7 0.6 0.5"/>
    <material name="textured" texture="board"/>
    <material name="plain" rgba="0.2 0.4 0.6 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="1 1 2" dir="0 0 -1" diffuse="0.7 0.7 0.7" specular="0.3 0.3 0.3"/>
    <camera name="front" pos="1 0 1" xyaxes="0 1 0 -0.7 0 0.7"/>
    <camera name="other" pos="0 1 1"/>
    <geom name="floor" type="plane" size="1 1 0.1" material="textured"/>
    <geom name="plain_box" type="box" size="0.1 0.1 0.1" pos="0 0 0.2" material="plain"/>
    <geom name="red_ball" type="sphere" size="0.1" pos="0.3 0 0.2" rgba="1 0 0 1"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def tiny_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(_TINY_XML)


def _fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    names = (
        "geom_rgba",
        "mat_rgba",
        "mat_specular",
        "mat_reflectance",
        "tex_data",
        "light_pos",
        "light_dir",
        "light_diffuse",
        "light_active",
        "cam_pos",
        "cam_quat",
        "cam_fovy",
    )
    return {name: getattr(model, name).copy() for name in names}


def _changed(before: dict[str, np.ndarray], after: dict[str, np.ndarray]) -> set[str]:
    return {name for name in before if not np.array_equal(before[name], after[name])}


@pytest.mark.parametrize(
    "make, owned",
    [
        (lambda m: ColorDistraction(m), {"geom_rgba", "mat_rgba", "mat_specular", "mat_reflectance", "tex_data"}),
        (lambda m: LightingDistraction(m, active_probability=1.0), {"light_pos", "light_dir", "light_diffuse"}),
        (lambda m: CameraDistraction(m, ["front"]), {"cam_pos", "cam_quat", "cam_fovy"}),
    ],
    ids=["color", "lighting", "camera"],
)
def test_distraction_is_a_seeded_function_of_the_defaults(tiny_model, make, owned):
    defaults = _fields(tiny_model)
    distraction = make(tiny_model)
    distraction.sample(np.random.default_rng(1))
    first = _fields(tiny_model)
    assert _changed(defaults, first) == owned  # it touches exactly its own fields
    distraction.sample(np.random.default_rng(2))
    assert _changed(first, _fields(tiny_model)) == owned  # another draw, other values
    distraction.sample(np.random.default_rng(1))
    assert not _changed(first, _fields(tiny_model))  # drawn around the defaults, not compounded
    distraction.restore()
    assert not _changed(defaults, _fields(tiny_model))


def test_camera_distraction_stays_in_its_ranges(tiny_model):
    front = mujoco.mj_name2id(tiny_model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
    pos, quat, fovy = tiny_model.cam_pos[front].copy(), tiny_model.cam_quat[front].copy(), tiny_model.cam_fovy[front]
    other_quat = tiny_model.cam_quat[1 - front].copy()
    distraction = CameraDistraction(tiny_model, ["front"], position_range=0.01, rotation_angle=0.087, fovy_range=5.0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        distraction.sample(rng)
        assert np.all(np.abs(tiny_model.cam_pos[front] - pos) <= 0.01)
        angle = 2 * np.arccos(min(1.0, abs(float(np.dot(tiny_model.cam_quat[front], quat)))))
        assert 0 < angle <= 0.087 + 1e-9
        assert abs(tiny_model.cam_fovy[front] - fovy) <= 5.0
    np.testing.assert_array_equal(tiny_model.cam_quat[1 - front], other_quat)  # only the named camera moves


def test_lighting_distraction_switches_the_light_off_about_half_the_time(tiny_model):
    distraction = LightingDistraction(tiny_model)
    rng = np.random.default_rng(0)
    on = []
    for _ in range(200):
        distraction.sample(rng)
        on.append(bool(tiny_model.light_active[0]))
        assert np.all((tiny_model.light_diffuse[0] >= 0.6 - 1e-6) & (tiny_model.light_diffuse[0] <= 0.8 + 1e-6))
        np.testing.assert_allclose(np.linalg.norm(tiny_model.light_dir[0]), 1.0, rtol=1e-6)
    assert 60 < sum(on) < 140


def test_color_distraction_respects_material_colors(tiny_model):
    floor, box, ball = (
        mujoco.mj_name2id(tiny_model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in ("floor", "plain_box", "red_ball")
    )
    rgba = tiny_model.geom_rgba.copy()
    distraction = ColorDistraction(tiny_model)
    assert distraction.changed_textures == (0,)
    distraction.sample(np.random.default_rng(0))
    # Geoms drawn in their material's color keep MuJoCo's default grey, which defers to the material.
    np.testing.assert_array_equal(tiny_model.geom_rgba[[floor, box]], rgba[[floor, box]])
    assert not np.array_equal(tiny_model.geom_rgba[ball], rgba[ball])
    assert np.all(np.abs(tiny_model.geom_rgba[ball, :3] - rgba[ball, :3]) <= 0.2 + 1e-6)

    tinted = mujoco.MjModel.from_xml_string(_TINY_XML)
    cheap = ColorDistraction(tinted, recolor_textures=False)
    cheap.sample(np.random.default_rng(0))
    assert cheap.changed_textures == ()
    textured = mujoco.mj_name2id(tinted, mujoco.mjtObj.mjOBJ_MATERIAL, "textured")
    assert not np.array_equal(tinted.mat_rgba[textured], np.ones(4, dtype=np.float32))  # tinted instead


def test_static_distractions_draw_each_from_its_own_stream(tiny_model):
    other = mujoco.MjModel.from_xml_string(_TINY_XML)
    color_only = StaticDistractions({"color": ColorDistraction(tiny_model)})
    color_and_camera = StaticDistractions({"color": ColorDistraction(other), "camera": CameraDistraction(other)})
    with pytest.raises(RuntimeError, match="seed"):
        color_only.sample()
    color_only.seed(np.random.SeedSequence(7))
    color_and_camera.seed(np.random.SeedSequence(7))
    assert color_only.sample() == color_and_camera.sample() == (0,)
    # Adding the camera distraction leaves the colors of the same seed unchanged.
    np.testing.assert_array_equal(tiny_model.geom_rgba, other.geom_rgba)
    np.testing.assert_array_equal(tiny_model.tex_data, other.tex_data)


def test_each_distraction_reports_its_current_values(tiny_model):
    color = ColorDistraction(tiny_model)
    lighting = LightingDistraction(tiny_model, active_probability=1.0)
    camera = CameraDistraction(tiny_model, ["front"])
    distractions = StaticDistractions({"color": color, "lighting": lighting, "camera": camera})
    distractions.seed(np.random.SeedSequence(3))
    distractions.sample()
    state = distractions.state()
    assert set(state) == {
        "color_geom_rgb",
        "color_material_rgb",
        "color_material_reflectance",
        "color_texture_patterns",
        "light_pos",
        "light_dir",
        "light_diffuse",
        "light_specular",
        "light_ambient",
        "light_active",
        "camera_pos",
        "camera_quat",
        "camera_fovy",
    }
    ball = mujoco.mj_name2id(tiny_model, mujoco.mjtObj.mjOBJ_GEOM, "red_ball")
    front = mujoco.mj_name2id(tiny_model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
    np.testing.assert_allclose(state["color_geom_rgb"], tiny_model.geom_rgba[[ball], :3], atol=1e-6)
    np.testing.assert_allclose(state["light_pos"], tiny_model.light_pos[[0]], atol=1e-6)
    np.testing.assert_allclose(state["camera_pos"], tiny_model.cam_pos[[front]], atol=1e-6)
    np.testing.assert_allclose(state["camera_fovy"], tiny_model.cam_fovy[[front]], atol=1e-5)
    assert state["light_active"].tolist() == [True] and len(state["color_texture_patterns"]) == 1
    assert state["color_texture_patterns"][0] in ("rgb", "checker", "noise", "gradient")
    # Copies: keeping or changing them leaves the model alone, and the next draw reports other values.
    state["camera_pos"][:] = 0.0
    assert not np.allclose(tiny_model.cam_pos[front], 0.0)
    distractions.sample()
    assert not np.allclose(distractions.state()["light_pos"], state["light_pos"])
    distractions.restore()
    assert distractions.state()["color_texture_patterns"] == ()


# ---------------------------------------------------------------------------------------------- the environment


def test_info_holds_the_episodes_distraction_values():
    env = gym.make(
        "Robosuite/door-panda-color-lighting-camera-pixels-v0",
        render_size=32,
        render_quality="fast",
        horizon=3,
        recolor_textures=False,
    )
    try:
        _, info = env.reset(seed=0)
        for key in (
            "color_geom_rgb",
            "color_material_rgb",
            "light_pos",
            "light_dir",
            "light_diffuse",
            "light_active",
            "camera_pos",
            "camera_quat",
            "camera_fovy",
        ):
            assert key in info, sorted(info)
        model = env.unwrapped.task.sim.model._model
        camera = env.unwrapped._camera_id
        np.testing.assert_allclose(info["camera_pos"], model.cam_pos[[camera]], atol=1e-6)
        np.testing.assert_allclose(info["light_diffuse"], model.light_diffuse, atol=1e-6)
        _, _, _, _, step_info = env.step(np.zeros(7, np.float32))
        assert step_info["is_success"] is step_info["success"] is False
        for key in ("color_geom_rgb", "light_pos", "camera_quat"):  # static: the same all episode
            np.testing.assert_array_equal(step_info[key], info[key])
        _, other = env.reset(seed=1)
        assert not np.allclose(other["camera_pos"], info["camera_pos"])
        assert not np.allclose(other["color_geom_rgb"], info["color_geom_rgb"])
    finally:
        env.close()


def test_short_panda_episode_truncates_and_never_terminates():
    env = RobosuiteDoorEnv("Panda", render_quality="fast", horizon=3, render_mode="rgb_array")
    try:
        assert env.action_space.shape == (7,)
        assert env.observation_space[PROPRIO_KEY].shape == (32,)  # robosuite <= 1.4's proprio-state, as CoRe
        global_state = np.random.get_state()[1].copy()
        obs, info = env.reset(seed=0)
        assert obs in env.observation_space and info == {"success": False}  # no distraction, nothing else to report
        assert obs[IMAGE_KEY].shape == (128, 128, 3) and obs[IMAGE_KEY].dtype == np.uint8
        assert obs[PROPRIO_KEY].dtype == np.float32
        # Upright, as robosuite's own camera observable under IMAGE_CONVENTION = "opencv" (which flips OpenGL's rows).
        env.task.sim._render_context_offscreen.gl_ctx.make_current()
        robosuite_frame = env.task.sim.render(width=256, height=256, camera_name="frontview")
        np.testing.assert_array_equal(env.render(), robosuite_frame[:: IMAGE_CONVENTION_MAPPING["opencv"]])
        flags = []
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert obs in env.observation_space and 0.0 <= reward <= 1.0 and info["success"] is False
            flags.append((terminated, truncated))
        assert flags == [(False, False), (False, False), (False, True)]
        np.testing.assert_array_equal(np.random.get_state()[1], global_state)  # nothing draws from global NumPy
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(7))
        sim = env.task.sim
        env.reset()
        assert env.task.sim is sim  # a soft reset: the simulation is not rebuilt
        assert env.step(np.zeros(7))[3] is False  # a new episode counts from zero
        assert env.task.sim.model.vis.quality.offsamples == 0  # the fast mode: no MSAA
    finally:
        env.close()
    env.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()


@pytest.fixture(scope="module")
def distracted_env():
    env = RobosuiteDoorEnv("Panda", randomize_color_lighting=True, randomize_camera=True, render_mode="rgb_array")
    yield env
    env.close()


def _mean_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


@pytest.mark.slow
def test_seeding_gives_the_same_first_frame_and_different_seeds_differ(distracted_env):
    env = distracted_env
    first, _ = env.reset(seed=11)
    door_pose = env.task.sim.model.body_pos.copy()
    env.reset(seed=12)
    other, _ = env.reset(seed=13)
    assert _mean_abs_diff(first[IMAGE_KEY], other[IMAGE_KEY]) > 1.0
    again, _ = env.reset(seed=11)
    np.testing.assert_array_equal(first[IMAGE_KEY], again[IMAGE_KEY])
    np.testing.assert_array_equal(first[PROPRIO_KEY], again[PROPRIO_KEY])
    np.testing.assert_array_equal(door_pose, env.task.sim.model.body_pos)  # the door placement is seeded too


@pytest.mark.slow
def test_distractions_are_static_and_already_in_the_first_frame(distracted_env):
    env = distracted_env
    top, left, height, width = env.crop_box
    # A second live env, built after the first: robosuite would send every render to the newest GL context.
    clean = RobosuiteDoorEnv("Panda", render_mode="rgb_array")
    try:
        clean_obs, _ = clean.reset(seed=5)
        clean_camera = clean.camera_pose()
        obs, _ = env.reset(seed=5)
        # Same seed, same task stream: the same arm state, but a distracted picture from a moved camera.
        np.testing.assert_array_equal(obs[PROPRIO_KEY], clean_obs[PROPRIO_KEY])
        assert _mean_abs_diff(obs[IMAGE_KEY], clean_obs[IMAGE_KEY]) > 2.0
        camera = env.camera_pose()
        assert not np.allclose(camera[0], clean_camera[0])
        # The first observation shows this episode's distraction (not one step late): rendering again agrees, and
        # each env renders its own scene.
        np.testing.assert_array_equal(obs[IMAGE_KEY], env._render_frame()[top : top + height, left : left + width])
        np.testing.assert_array_equal(env.render(), env._render_frame())
        np.testing.assert_array_equal(clean.render(), clean._render_frame())
    finally:
        clean.close()

    model = env.task.sim.model._model
    colors, lights = model.geom_rgba.copy(), model.light_pos.copy()
    for _ in range(3):
        env.step(env.action_space.sample())
        np.testing.assert_array_equal(env.camera_pose()[0], camera[0])
        np.testing.assert_array_equal(env.camera_pose()[1], camera[1])
    np.testing.assert_array_equal(model.geom_rgba, colors)
    np.testing.assert_array_equal(model.light_pos, lights)
    env.reset()  # no seed: the streams go on, so the next episode is distracted differently
    assert not np.allclose(env.camera_pose()[0], camera[0])
    assert not np.array_equal(model.geom_rgba, colors)


@pytest.mark.slow
@pytest.mark.parametrize(
    "env_id", ["Robosuite/door-panda-color-lighting-camera-v0", "Robosuite/door-jaco-color-lighting-pixels-v0"]
)
def test_gymnasium_check_env(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, render_mode="rgb_array", render_quality="fast")
    try:
        assert env.unwrapped.horizon == 500
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot, proprio_dim", [("Panda", 32), ("Jaco", 40)])
def test_action_and_proprio_dimensions(robot, proprio_dim):
    env = RobosuiteDoorEnv(robot, proprio="core")
    try:
        # 6-D OSC_POSE delta plus one gripper dimension, for the parallel Panda gripper and the three-finger Jaco one.
        assert env.action_space.shape == (7,)
        np.testing.assert_array_equal(env.action_space.low, -np.ones(7))
        assert env.observation_space[PROPRIO_KEY].shape == (proprio_dim,)
    finally:
        env.close()
    full = RobosuiteDoorEnv(robot, proprio="full", pixels_only=True)
    try:
        assert isinstance(full.observation_space, gym.spaces.Box) and full.observation_space.shape == (128, 128, 3)
    finally:
        full.close()


@pytest.mark.slow
def test_subproc_vec_env_of_two_steps():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec_env = make_vec_env(
        "distracting_envs:Robosuite/door-jaco-color-lighting-camera-pixels-v0",
        n_envs=2,
        seed=0,
        vec_env_cls=SubprocVecEnv,
        env_kwargs={"render_quality": "fast"},
    )
    try:
        obs = vec_env.reset()
        assert obs.shape == (2, 128, 128, 3) and obs.dtype == np.uint8
        assert _mean_abs_diff(obs[0], obs[1]) > 1.0  # per-worker seeds: different distractions
        for _ in range(3):
            obs, rewards, dones, infos = vec_env.step(np.stack([vec_env.action_space.sample() for _ in range(2)]))
        assert obs.shape == (2, 128, 128, 3) and not dones.any() and all("success" in info for info in infos)
    finally:
        vec_env.close()


@pytest.mark.slow
def test_full_episode_is_500_steps():
    env = gym.make("Robosuite/door-panda-clean-pixels-v0", render_quality="fast")
    try:
        env.reset(seed=0)
        steps, truncated = 0, False
        while not truncated:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            assert not terminated
            steps += 1
        assert steps == 500
    finally:
        env.close()
