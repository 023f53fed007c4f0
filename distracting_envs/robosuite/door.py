"""``RobosuiteDoorEnv``: robosuite's door-opening task as a Gymnasium environment, in the CoRe paper's setting.

One agent step is one 20 Hz control step of the operational-space controller (25 physics steps) followed by one render
of the front-view camera. Episodes last ``horizon`` (500) steps and end with ``truncated=True``; the task has no
terminal state. Static distractions (colors, lighting, camera pose) are sampled at every reset, before the first
frame is rendered, and stay fixed for the episode.

The frame is rendered by this class, not by robosuite's camera observable: one render per step and per reset, made
upright here (OpenGL rows start at the bottom; the result equals robosuite's ``IMAGE_CONVENTION = "opencv"`` without
relying on that process-global macro), and with this environment's GL context made current first, so that several
environments can render in one process.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from distracting_envs.actions import check_action
from distracting_envs.human import check_render_mode, human_metadata, make_with_human_rendering
from distracting_envs.robosuite.camera import CameraDistraction
from distracting_envs.robosuite.color import ColorDistraction
from distracting_envs.robosuite.distractions import Distraction, StaticDistractions
from distracting_envs.robosuite.lighting import LightingDistraction
from distracting_envs.robosuite.settings import (
    DOOR_CAMERA,
    DOOR_CROP_BOX,
    DOOR_HORIZON,
    DOOR_RENDER_SIZE,
    IMAGE_KEY,
    PROPRIO_KEY,
    PROPRIO_KEYS,
    ROBOTS,
)
from distracting_envs.robosuite.task import RENDER_QUALITIES, DoorTask, make_door_task, raw_data, raw_model

DoorObs = dict[str, np.ndarray] | np.ndarray


def resolve_robot(robot: str) -> str:
    """The robosuite robot name for ``robot`` (a robosuite name or an ID's arm name, any case)."""
    by_lower = {name.lower(): name for name in ROBOTS.values()} | {arm.lower(): name for arm, name in ROBOTS.items()}
    try:
        return by_lower[str(robot).lower()]
    except KeyError:
        raise ValueError(f"Unknown robot {robot!r}; expected one of {', '.join(map(repr, ROBOTS.values()))}.") from None


def resolve_crop_box(crop_box: Sequence[int] | None, render_size: int) -> tuple[int, int, int, int]:
    """Check a (top, left, height, width) crop of the upright frame; ``None`` gives the default, scaled to the size."""
    if crop_box is None:
        scale = render_size / DOOR_RENDER_SIZE
        top, left, height, width = (int(round(v * scale)) for v in DOOR_CROP_BOX)
        return top, left, height, width
    box = tuple(crop_box)
    if len(box) != 4 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in box):
        raise ValueError(f"crop_box must be four ints (top, left, height, width), got {crop_box!r}.")
    top, left, height, width = (int(v) for v in box)
    if top < 0 or left < 0 or height < 1 or width < 1 or top + height > render_size or left + width > render_size:
        raise ValueError(
            f"crop_box {box} (top, left, height, width) does not fit in the {render_size}x{render_size} frame."
        )
    return top, left, height, width


class RobosuiteDoorEnv(gym.Env[DoorObs, np.ndarray]):
    """Open a door with a Panda or Jaco arm from the front-view camera, under optional static distractions.

    Observation: with ``pixels_only=False`` a Dict of ``"image"`` (the crop of the upright frame, uint8 HWC) and
    ``"proprio"`` (float32); with ``pixels_only=True`` the image Box alone. Action: the 6-D end-effector pose delta of
    ``OSC_POSE`` (x, y, z, axis-angle) and the gripper (+1 closes), all in [-1, 1]. Reward: robosuite's shaped door
    reward (1 when open, else reaching plus handle-turning terms, at most 0.5). ``info["success"]`` (and, after a step,
    ``info["is_success"]``, which SB3 reads) is True while the door hinge is open more than 0.3 rad. ``info`` also holds
    the episode's distraction values: with color-lighting, ``color_geom_rgb``, ``color_material_rgb``,
    ``color_material_reflectance``, ``color_texture_patterns`` and ``light_pos``, ``light_dir``, ``light_diffuse``,
    ``light_specular``, ``light_ambient``, ``light_active``; with the camera distraction also ``camera_pos``,
    ``camera_quat`` and ``camera_fovy`` (see each distraction's ``state()``).

    :param robot: ``"Panda"`` or ``"Jaco"`` (the ID arm names ``"panda"``/``"jaco"`` are accepted too).
    :param randomize_color_lighting: sample geom, material and texture colors and the lighting at each reset.
    :param randomize_camera: also sample the camera pose and field of view at each reset.
    :param pixels_only: observe the image alone (the paper's "only RGB inputs" variant).
    :param render_mode: ``None`` or ``"rgb_array"`` (``render()`` then returns the full upright frame); ``"human"``
        through ``gym.make`` or :func:`make_door_env`.
    :param render_size: side of the square rendered frame (CoRe: 256).
    :param crop_box: (top, left, height, width) of the observed crop in the upright frame; ``None`` for the 128x128
        centre of CoRe's crop box (rows 48:176, cols 40:168 of a 256 frame, scaled for other sizes);
        ``(0, 0, render_size, render_size)`` for the whole frame.
    :param render_quality: ``"default"`` (the model's: 4x MSAA) or ``"fast"`` (MSAA and the shadow map off; about
        1.4x the steps/s on a software renderer, mean pixel change about 1.4/255).
    :param horizon: steps per episode.
    :param proprio: ``"core"`` (robosuite <= 1.4's proprio-state, as CoRe: 32-D Panda, 40-D Jaco) or ``"full"``
        (robosuite 1.5's: 50-D / 58-D).
    :param recolor_textures: the color distraction draws patterns into the textures (CoRe's behaviour; about 0.3 s
        per reset to draw and upload them); ``False`` tints textured materials instead, for cheaper resets.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    action_space: spaces.Box  # a Box, as check_action needs: step clips to its bounds

    def __init__(
        self,
        robot: str = "Panda",
        randomize_color_lighting: bool = False,
        randomize_camera: bool = False,
        pixels_only: bool = False,
        render_mode: str | None = None,
        render_size: int = DOOR_RENDER_SIZE,
        crop_box: Sequence[int] | None = None,
        render_quality: str = "default",
        horizon: int = DOOR_HORIZON,
        proprio: str = "core",
        recolor_textures: bool = True,
    ) -> None:
        # Check every argument before the simulation (seconds to build) exists.
        robot = resolve_robot(robot)
        check_render_mode(render_mode, self.metadata["render_modes"])
        if not isinstance(render_size, (int, np.integer)) or isinstance(render_size, bool) or render_size < 1:
            raise ValueError(f"render_size must be a positive int, got {render_size!r}.")
        if render_quality not in RENDER_QUALITIES:
            raise ValueError(f"Unknown render_quality {render_quality!r}; expected {', '.join(RENDER_QUALITIES)}.")
        if not isinstance(horizon, (int, np.integer)) or isinstance(horizon, bool) or horizon < 1:
            raise ValueError(f"horizon must be a positive int, got {horizon!r}.")
        if proprio not in PROPRIO_KEYS:
            raise ValueError(f"Unknown proprio {proprio!r}; expected one of {', '.join(PROPRIO_KEYS)}.")

        self.robot = robot
        self.randomize_color_lighting = bool(randomize_color_lighting)
        self.randomize_camera = bool(randomize_camera)
        self.pixels_only = bool(pixels_only)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.crop_box = resolve_crop_box(crop_box, self.render_size)
        self.render_quality = render_quality
        self.horizon = int(horizon)
        self.proprio = proprio

        self._task: DoorTask | None = make_door_task(robot, self.horizon, render_quality, seed=0)
        self._distractions = StaticDistractions({})
        try:
            model = raw_model(self._task)
            self._camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, DOOR_CAMERA)
            distractions: dict[str, Distraction] = {}
            if self.randomize_color_lighting:
                distractions["color"] = ColorDistraction(model, recolor_textures=recolor_textures)
                distractions["lighting"] = LightingDistraction(model)
            if self.randomize_camera:
                distractions["camera"] = CameraDistraction(model, camera_names=[DOOR_CAMERA])
            self._distractions = StaticDistractions(distractions)
            proprio_parts = self._proprio_parts(self._task._get_observations(force_update=True))
        except BaseException:
            self.close()  # do not leave a render context behind
            raise

        _, _, crop_height, crop_width = self.crop_box
        pixels_space = spaces.Box(0, 255, (crop_height, crop_width, 3), np.uint8)
        proprio_dim = int(sum(np.size(v) for v in proprio_parts))
        proprio_space = spaces.Box(-np.inf, np.inf, (proprio_dim,), np.float32)
        # gymnasium types a Dict space's samples as dict[str, Space]; they are dict[str, ndarray] (DoorObs).
        self.observation_space = (
            pixels_space
            if self.pixels_only
            else cast(spaces.Space[DoorObs], spaces.Dict({IMAGE_KEY: pixels_space, PROPRIO_KEY: proprio_space}))
        )
        low, high = self._task.action_spec
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

        self._rngs_seeded = False
        self._steps: int | None = None  # None until the first reset
        self._frame: np.ndarray | None = None

    # ------------------------------------------------------------------ Gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[DoorObs, dict[str, Any]]:
        """Start an episode: re-place the door, re-draw the joint noise and every distraction, render the first frame.

        :param seed: seeds the door placement, the joint noise and every distraction (each from its own stream); with
            ``None`` the streams continue (they are seeded from fresh entropy at the first reset).
        :param options: unused.
        """
        super().reset(seed=seed)
        task = self._require_open()
        if seed is not None or not self._rngs_seeded:
            task_seed, distraction_seed = np.random.SeedSequence(int(self.np_random.integers(2**63))).spawn(2)
            task.reseed(np.random.default_rng(task_seed))
            self._distractions.seed(distraction_seed)
            self._rngs_seeded = True
        task.reset()
        if self._distractions:
            self._upload_textures(self._distractions.sample())
            # Camera and light poses reach mjData (what the renderer reads) only through mj_forward.
            mujoco.mj_forward(raw_model(task), raw_data(task))
        robosuite_obs = task._get_observations(force_update=True)
        self._steps = 0
        return self._observation(robosuite_obs), self._info(bool(task._check_success()))

    def step(self, action: np.ndarray) -> tuple[DoorObs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply one 20 Hz control step and render the next frame.

        :param action: the 7-D action; finite values are clipped to [-1, 1] (Gymnasium's ``ClipAction`` rule), NaN,
            inf or another shape raise ``ValueError``.
        """
        task = self._require_open()
        if self._steps is None:
            raise RuntimeError("Call reset() before step().")
        if self._steps >= self.horizon:
            raise RuntimeError(f"The episode was truncated after {self.horizon} steps; call reset() before step().")
        action = check_action(action, self.action_space)
        robosuite_obs, reward, _, _ = task.step(action)
        self._steps += 1
        truncated = self._steps >= self.horizon
        info = self._info(bool(task._check_success()))
        info["is_success"] = info["success"]
        return self._observation(robosuite_obs), float(reward), False, truncated, info

    def render(self) -> np.ndarray | None:
        """The full upright frame of the latest observation (``render_mode="rgb_array"``), or ``None``."""
        if self.render_mode is None:
            return None
        self._require_open()
        frame = self._frame if self._frame is not None else self._render_frame()
        return frame.copy()

    def close(self) -> None:
        """Free the simulation and its render context; calling it again does nothing."""
        if self._task is None:
            return
        context = self._task.sim._render_context_offscreen
        if context is not None:
            # robosuite frees the GL objects without selecting a context: make sure they are this env's.
            context.gl_ctx.make_current()
        self._task.close()
        self._task = None
        self._frame = None
        # The distractions hold the model and copies of its defaults (textures: about 20 MB).
        self._distractions = StaticDistractions({})

    # ------------------------------------------------------------------ introspection

    @property
    def task(self) -> DoorTask:
        """The underlying robosuite Door task."""
        return self._require_open()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of the observed camera, as the renderer sees it."""
        data = raw_data(self._require_open())
        return data.cam_xpos[self._camera_id].copy(), data.cam_xmat[self._camera_id].reshape(3, 3).copy()

    # ------------------------------------------------------------------ internals

    def _require_open(self) -> DoorTask:
        if self._task is None:
            raise RuntimeError("The environment is closed.")
        return self._task

    def _info(self, success: bool) -> dict[str, Any]:
        # The episode's distraction values, as the DCS env reports its own: what this frame was drawn under.
        return {"success": success, **self._distractions.state()}

    def _proprio_parts(self, robosuite_obs: dict[str, np.ndarray]) -> list[np.ndarray]:
        missing = [k for k in PROPRIO_KEYS[self.proprio] if k not in robosuite_obs]
        if missing:
            raise KeyError(f"robosuite gave no {', '.join(missing)} observation for {self.robot}.")
        return [np.ravel(robosuite_obs[k]) for k in PROPRIO_KEYS[self.proprio]]

    def _observation(self, robosuite_obs: dict[str, np.ndarray]) -> DoorObs:
        self._frame = self._render_frame()
        top, left, height, width = self.crop_box
        # A copy, so no two observations share memory (Gymnasium's checker requires it; buffers may keep them).
        pixels = np.ascontiguousarray(self._frame[top : top + height, left : left + width])
        if self.pixels_only:
            return pixels
        proprio = np.concatenate(self._proprio_parts(robosuite_obs)).astype(np.float32)
        return {IMAGE_KEY: pixels, PROPRIO_KEY: proprio}

    def _render_frame(self) -> np.ndarray:
        context = self._require_open().sim._render_context_offscreen
        # robosuite makes a context current only when creating it: with several envs in a process, the newest one
        # would receive every render.
        context.gl_ctx.make_current()
        context.render(width=self.render_size, height=self.render_size, camera_id=self._camera_id)
        # OpenGL's first row is the bottom one.
        return context.read_pixels(self.render_size, self.render_size)[::-1]

    def _upload_textures(self, texture_ids: Sequence[int]) -> None:
        if not texture_ids:
            return
        task = self._require_open()
        context = task.sim._render_context_offscreen
        context.gl_ctx.make_current()
        for tex_id in texture_ids:
            mujoco.mjr_uploadTexture(raw_model(task), context.con, tex_id)


def make_door_env(**kwargs: Any) -> gym.Env:
    """The entry point of every ``Robosuite/door-...`` ID: :class:`RobosuiteDoorEnv`, with ``render_mode="human"``
    inside Gymnasium's ``HumanRendering`` window (needs pygame and a display, see :mod:`distracting_envs.human`).

    :param kwargs: the arguments of :class:`RobosuiteDoorEnv`.
    """
    return make_with_human_rendering(RobosuiteDoorEnv, **kwargs)


# Checks of env kwargs (e.g. in configs) read the entry point's signature: show them the class's options.
make_door_env.__signature__ = inspect.signature(RobosuiteDoorEnv)  # type: ignore[attr-defined]
# gym.make and enjoy read the render modes from the entry point: it takes the class's and "human".
make_door_env.metadata = human_metadata(RobosuiteDoorEnv)  # type: ignore[attr-defined]
