"""``DistractingControlEnv``: a Gymnasium env over dm_control with the suite's distractions.

The distractions are the dm_env wrappers of :mod:`background`, :mod:`camera` and :mod:`color`, composed in the suite's
order (inner to outer: background, camera, color). The Gymnasium env steps that same wrapped dm_env environment
``action_repeat`` times per agent step (so the distractions advance once per physics control step, as in the suite),
uploads the skybox once and renders once per agent step. Its dm_env twin, :func:`make_dm_env`, is in :mod:`compose`.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import cv2
import gymnasium as gym
import numpy as np
from dm_control.mujoco import engine as mujoco_engine

from distracting_envs.actions import check_action
from distracting_envs.dcs.background import SUITE_TEXTURE_SIZE
from distracting_envs.dcs.compose import (  # noqa: F401  (make_dm_env and build_distraction_wrappers: public here)
    DISTRACTION_TYPES,
    build_distraction_wrappers,
    check_distractions,
    iter_distractions,
    make_dm_env,
)
from distracting_envs.dcs.options import load_suite
from distracting_envs.dcs.tasks import EPISODE_PHYSICS_STEPS, default_action_repeat, default_camera_id
from distracting_envs.dcs.videos import canonical_split
from distracting_envs.human import check_render_mode, human_metadata, make_with_human_rendering

RENDER_QUALITIES = ("default", "fast")
#: dm_control's default render size (rows, columns), which the suite and CoRe render at.
DEFAULT_RENDER_SIZE = (240, 320)
#: The frame's key with ``pixels_only=False`` (dm_control's pixel wrapper's default).
PIXELS_KEY = "pixels"


def _state_space(spec: Any) -> gym.spaces.Box:
    return gym.spaces.Box(-np.inf, np.inf, spec.shape, dtype=spec.dtype)


class DistractingControlEnv(gym.Env):
    """A dm_control task from pixels under the Distracting Control Suite's distractions.

    Observations are ``Box(0, 255, (height, width, 3), uint8)`` frames: rendered at ``render_height × render_width``
    (dm_control's 240×320 by default, as in CoRe) and resized with area interpolation; pass the observation size as
    the render size to render directly at it. One render per agent step; the action is repeated
    ``action_repeat`` times and the rewards summed. Episodes last ``episode_length`` physics control steps and end
    with ``truncated=True`` (``terminated`` only if a task itself terminates).

    :param domain: dm_control domain.
    :param task: dm_control task.
    :param distractions: any of ``"background"``, ``"camera"``, ``"color"``; empty for the clean task.
    :param difficulty: ``"easy"``, ``"medium"`` or ``"hard"`` (needed with distractions, unless their ``*_kwargs``
        give every setting).
    :param dynamic: distractions change every control step (True) or are drawn once per episode (False).
    :param pixels_only: observe the frame alone (a Box); ``False``: a Dict of ``"pixels"`` and the task's state
        observations (dm_control's keys, e.g. ``"position"``, ``"velocity"``), as the suite's ``pixels_only=False``.
    :param height: observation height.
    :param width: observation width.
    :param render_height: rendered height before resizing (default: 240, or ``height`` in fast mode).
    :param render_width: rendered width before resizing (default: 320, or the width that keeps 240:320's aspect at
        ``height`` rows in fast mode, so the view is the same as the default pipeline's).
    :param render_quality: ``"default"`` keeps the model's shadows and 4× multisampling (what the suite and CoRe
        rendered); ``"fast"`` turns both off and renders only as many rows as the observation has (the same view,
        several times faster on a software renderer, different pixels). Opt-in.
    :param action_repeat: physics control steps per agent step (default: the paper's value for the task, else 1).
    :param episode_length: physics control steps per episode (the suite: 1000).
    :param camera_id: rendered camera (default: the suite's, 2 for quadruped, else 0).
    :param split: background video list, ``"train"`` or ``"validation"``.
    :param background_dataset_path: DAVIS ``JPEGImages/480p`` folder (default ``$DCS_DAVIS_PATH``; if neither is set,
        the built-in procedural videos are used and a warning says so).
    :param background_videos: a count of the split's first videos, or an explicit list of names, of which a
        difficulty keeps its first N as in the suite (default: the difficulty's count: easy 4, medium 8, hard all).
    :param background_texture_size: side of the skybox image uploaded per frame; the suite uploads 800×800, which costs
        ~25 ms per upload on a software renderer. ``"auto"`` (default) picks :func:`auto_texture_size`: 384 when a
        large render is downsampled to the observation (the default 240×320 → 100×100 pipeline; measured mean
        absolute difference to the 800 upload 0.4 intensity levels on the observation, 0.8 on the render), and
        800 otherwise, where a smaller texture changes the mipmapped sky by more than one level; the fast mode
        uses a texture about the observation's size.
    :param video_alpha: the suite's ``video_alpha``: sky = alpha * video + (1 - alpha) * the task's own sky.
    :param background_kwargs: the suite's overrides of the background settings: ``dataset_path``,
        ``dataset_videos`` (``"train"``, ``"val"`` or a list), ``num_videos``, ``video_alpha``,
        ``ground_plane_alpha``, ``dynamic``.
    :param camera_kwargs: the suite's overrides of the camera settings (``horizontal_delta``, ``vertical_delta``,
        ``max_zoom_in_percent``, ``max_zoom_out_percent``, ``roll_delta``, ``max_vel``, ``vel_std``,
        ``max_roll_vel``, ``roll_std``, ``limit_to_upper_quadrant``).
    :param color_kwargs: the suite's overrides of the color settings (``max_delta``, ``step_std``).
    :param task_kwargs: arguments of the dm_control task, e.g. ``{"time_limit": 5}`` (seconds; the episode also
        ends at ``episode_length``); ``random`` is refused: ``reset(seed=...)`` seeds the task.
    :param environment_kwargs: arguments of dm_control's ``control.Environment`` (e.g. ``n_sub_steps``,
        ``flat_observation``).
    :param visualize_reward: color the agent's materials by the reward, as in dm_control.
    :param render_mode: ``"rgb_array"`` (``render()`` returns the latest full-size frame) or ``None``; ``"human"``
        through ``gym.make`` or :func:`make_dcs_env`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    action_space: gym.spaces.Box  # a Box, as check_action needs: step clips to its bounds

    def __init__(
        self,
        domain: str,
        task: str,
        distractions: Sequence[str] = (),
        difficulty: str | None = None,
        dynamic: bool = False,
        *,
        pixels_only: bool = True,
        height: int = 100,
        width: int = 100,
        render_height: int | None = None,
        render_width: int | None = None,
        render_quality: str = "default",
        action_repeat: int | None = None,
        episode_length: int = EPISODE_PHYSICS_STEPS,
        camera_id: int | None = None,
        split: str = "train",
        background_dataset_path: str | os.PathLike | None = None,
        background_videos: Sequence[str] | int | None = None,
        background_texture_size: int | str = "auto",
        video_alpha: float = 1.0,
        background_kwargs: Mapping[str, Any] | None = None,
        camera_kwargs: Mapping[str, Any] | None = None,
        color_kwargs: Mapping[str, Any] | None = None,
        task_kwargs: Mapping[str, Any] | None = None,
        environment_kwargs: Mapping[str, Any] | None = None,
        visualize_reward: bool = False,
        render_mode: str | None = None,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        if render_quality not in RENDER_QUALITIES:
            raise ValueError(f"render_quality must be one of {RENDER_QUALITIES}, got {render_quality!r}.")
        for name, value in (("height", height), ("width", width), ("episode_length", episode_length)):
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}.")
        if action_repeat is None:
            action_repeat = default_action_repeat(domain, task)
        if not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat must be a positive int, got {action_repeat!r}.")
        self.domain, self.task_name = domain, task
        overrides = {"background": background_kwargs, "camera": camera_kwargs, "color": color_kwargs}
        self.distractions = check_distractions(distractions, difficulty, overrides)
        if task_kwargs and "random" in task_kwargs:
            raise ValueError("task_kwargs['random'] is not used: reset(seed=...) seeds the task and every distraction.")
        self.pixels_only = bool(pixels_only)
        self.difficulty, self.dynamic, self.split = difficulty, bool(dynamic), canonical_split(split)
        self.height, self.width = height, width
        if render_quality == "fast":
            fast_height = render_height or height
            self.render_height = fast_height
            self.render_width = render_width or round(fast_height * DEFAULT_RENDER_SIZE[1] / DEFAULT_RENDER_SIZE[0])
        else:
            self.render_height = render_height or DEFAULT_RENDER_SIZE[0]
            self.render_width = render_width or DEFAULT_RENDER_SIZE[1]
        self.render_quality = render_quality
        self.action_repeat = action_repeat
        self.episode_length = episode_length
        self.camera_id = camera_id if camera_id is not None else default_camera_id(domain, task)
        self.render_mode = render_mode

        if isinstance(background_texture_size, str):
            if background_texture_size != "auto":
                raise ValueError(f'background_texture_size must be an int or "auto", got {background_texture_size!r}.')
            background_texture_size = auto_texture_size(
                (self.render_height, self.render_width), (height, width), render_quality
            )
        self.background_texture_size = background_texture_size
        # No dm_control time limit unless asked for: the env counts the episode length itself.
        self._base = load_suite(
            domain,
            task,
            task_kwargs={"time_limit": float("inf"), **(task_kwargs or {})},
            environment_kwargs=environment_kwargs,
            visualize_reward=visualize_reward,
        )
        self.physics = self._base.physics
        cameras = int(self.physics.model.ncam)
        if not -1 <= self.camera_id < cameras:
            # dm_control would fail at the first render, deep in reset(), with an IndexError.
            raise ValueError(
                f"camera_id={self.camera_id}: {domain}-{task} has {cameras} cameras, so camera_id must be "
                f"in 0..{cameras - 1} (or -1, the free camera)"
            )
        self._configure_rendering()
        self._dm_env = build_distraction_wrappers(
            self._base,
            domain,
            self.distractions,
            difficulty,
            self.dynamic,
            self.camera_id,
            split=self.split,
            background_dataset_path=background_dataset_path,
            background_videos=background_videos,
            background_texture_size=background_texture_size,
            video_alpha=video_alpha,
            **{f"{kind}_kwargs": value for kind, value in overrides.items()},
        )
        self._distractions = {d.name: d for d in iter_distractions(self._dm_env)}
        background = self._distractions.get("background")
        if background is not None:
            background.defer_upload = True  # upload once per agent step, just before the render

        spec = self._base.action_spec()
        self.action_space = gym.spaces.Box(
            low=spec.minimum.astype(np.float32), high=spec.maximum.astype(np.float32), dtype=np.float32
        )
        pixels_space = gym.spaces.Box(0, 255, (height, width, 3), dtype=np.uint8)
        self._state_specs = self._base.observation_spec()
        self.observation_space = (
            pixels_space
            if self.pixels_only
            else gym.spaces.Dict(
                {**{key: _state_space(spec) for key, spec in self._state_specs.items()}, PIXELS_KEY: pixels_space}
            )
        )
        self.metadata = {
            **self.metadata,
            "render_fps": round(1.0 / (self._base.control_timestep() * action_repeat), 6),
        }
        self._frame: np.ndarray | None = None
        # Created at the first render, then reused (a new one per frame costs ~3 ms).
        self._camera: mujoco_engine.Camera | None = None
        self._physics_steps = 0
        self._closed = False

    # -- construction helpers -------------------------------------------------------------------------------------

    def _configure_rendering(self) -> None:
        quality = self.physics.model.vis.quality
        global_ = self.physics.model.vis.global_
        # Read when the GL contexts are created, i.e. at the first render: set them now.
        global_.offwidth = max(global_.offwidth, self.render_width)
        global_.offheight = max(global_.offheight, self.render_height)
        if self.render_quality == "fast":
            quality.shadowsize = 0
            quality.offsamples = 0

    # -- Gymnasium API --------------------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("The environment is closed.")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        self._check_open()
        super().reset(seed=seed)
        # One seed per random stream, all drawn from the env's generator: the same reset seed fixes physics, task and
        # every distraction; later unseeded resets continue the same generator, so episodes differ but reproduce.
        task_seed, *distraction_seeds = self.np_random.integers(0, 2**31 - 1, size=1 + len(DISTRACTION_TYPES))
        self._base.task.random.seed(int(task_seed))
        for kind, kind_seed in zip(DISTRACTION_TYPES, distraction_seeds):
            if kind in self._distractions:
                self._distractions[kind].random = np.random.RandomState(int(kind_seed))
        time_step = self._dm_env.reset()
        self._physics_steps = 0
        return self._observation(time_step), self._info()

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict]:
        """Repeat ``action`` ``action_repeat`` times and render the next frame.

        :param action: finite values, clipped to the action space (Gymnasium's ``ClipAction`` rule); NaN, inf or
            another shape raise ``ValueError`` before the simulator sees them.
        """
        self._check_open()
        action = check_action(action, self.action_space)
        reward = 0.0
        for _ in range(self.action_repeat):  # at least once: the constructor checks action_repeat >= 1
            time_step = self._dm_env.step(action)
            reward += time_step.reward or 0.0
            self._physics_steps += 1
            if time_step.last() or self._physics_steps >= self.episode_length:
                break
        terminated = bool(time_step.last() and time_step.discount == 0.0)
        truncated = not terminated and (time_step.last() or self._physics_steps >= self.episode_length)
        return self._observation(time_step), reward, terminated, bool(truncated), self._info()

    def task_state(self) -> dict[str, np.ndarray]:
        """The task's own state features, as dm_control's state-based suite observes them (e.g. cartpole:
        ``position`` = cart x, cos and sin of the pole angle; ``velocity``), for probes of a learned
        representation and for state-based baselines. The agent's observation stays the pixels."""
        return {
            key: np.array(value, dtype=np.float64)
            for key, value in self._base.task.get_observation(self.physics).items()
        }

    def render(self) -> np.ndarray | None:
        self._check_open()
        if self.render_mode != "rgb_array":
            return None
        if self._frame is None:
            self._render()
        assert self._frame is not None, "_render() keeps the camera's frame"
        return self._frame.copy()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._camera is not None:
            self._camera._scene.free()  # dm_control's own physics.render frees its scene the same way
            self._camera = None
        self.physics.free()

    # -- internals ------------------------------------------------------------------------------------------------

    def _observation(self, time_step: Any) -> np.ndarray | dict[str, np.ndarray]:
        pixels = self._render()
        if self.pixels_only:
            return pixels
        # dm_control's pixel wrapper's layout: the state observations, then the frame.
        state = {key: np.array(time_step.observation[key], dtype=spec.dtype) for key, spec in self._state_specs.items()}
        return {**state, PIXELS_KEY: pixels}

    def _render(self) -> np.ndarray:
        background = self._distractions.get("background")
        if background is not None:
            background.sync(self.physics)
        if self._camera is None:
            self._camera = mujoco_engine.Camera(self.physics, self.render_height, self.render_width, self.camera_id)
        # The camera renders into one reused buffer: keep a copy.
        frame = self._camera.render().copy()
        self._frame = frame
        if frame.shape[:2] == (self.height, self.width):
            return frame.copy()
        return cv2.resize(frame, (self.width, self.height), interpolation=cv2.INTER_AREA)

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {"physics_steps": self._physics_steps}
        for distraction in self._distractions.values():
            info.update(distraction.state())
        return info


#: Skybox side used when a render is at least twice the observation's size in each dimension (see
#: ``benchmarks/env_throughput.py --fidelity`` for the measurement behind it).
DOWNSAMPLED_TEXTURE_SIZE = 384


def auto_texture_size(render_size: tuple[int, int], observation_size: tuple[int, int], render_quality: str) -> int:
    """The skybox side ``background_texture_size="auto"`` uses.

    With the default quality, 384 when the render is downsampled at least 2× to the observation (the area resize hides
    the smaller texture's mipmap differences), else the suite's 800. The fast mode, which already changes pixels by
    dropping shadows and multisampling, takes a texture about 1.2× the observation's larger side (at least 128).
    """
    downsampled = all(r >= 2 * o for r, o in zip(render_size, observation_size))
    if render_quality == "fast":
        return int(min(SUITE_TEXTURE_SIZE, max(128, -(-int(1.2 * max(observation_size)) // 64) * 64)))
    return DOWNSAMPLED_TEXTURE_SIZE if downsampled else SUITE_TEXTURE_SIZE


def make_dcs_env(domain: str, task: str, *args: Any, **kwargs: Any) -> gym.Env:
    """The Gymnasium env for any dm_control suite task, e.g. ``make_dcs_env("hopper", "hop", distractions=...)``.

    The entry point of every ``DCS/...`` ID. The background distraction needs the model's texture 0 to be the skybox
    (true of the standard suite domains built on ``common/skybox.xml``, but not of fish, whose texture 0 is its
    grid); the camera distraction needs a fixed or trackcom camera. Other arguments are those of
    :class:`DistractingControlEnv`; ``render_mode="human"`` returns it inside Gymnasium's ``HumanRendering`` window
    (needs pygame and a display, see :mod:`distracting_envs.human`).
    """
    return make_with_human_rendering(DistractingControlEnv, domain, task, *args, **kwargs)


# Checks of env kwargs (e.g. in configs) read the entry point's signature: show them the class's options.
make_dcs_env.__signature__ = inspect.signature(DistractingControlEnv)  # type: ignore[attr-defined]
# gym.make and enjoy read the render modes from the entry point: it takes the class's and "human".
make_dcs_env.metadata = human_metadata(DistractingControlEnv)  # type: ignore[attr-defined]
