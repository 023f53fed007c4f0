"""Composing the distraction wrappers in the suite's order, and the dm_env twin of the Gymnasium env.

Inner to outer: dm_control environment, background, camera, color (then, in :func:`make_dm_env`, dm_control's pixel
wrapper), as in the suite's ``load``. Settings come from :mod:`distracting_envs.dcs.options`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import dm_env
import numpy as np

from distracting_envs.dcs import options
from distracting_envs.dcs.background import SUITE_TEXTURE_SIZE, BackgroundDistraction
from distracting_envs.dcs.background_sources import ProceduralVideoSource, VideoSource, default_video_source
from distracting_envs.dcs.camera import CameraDistraction
from distracting_envs.dcs.color import ColorDistraction
from distracting_envs.dcs.tasks import UNLIMITED_QUADRANT_DOMAINS, default_camera_id
from distracting_envs.dcs.videos import DAVIS_SPLITS, canonical_split, select_videos
from distracting_envs.dcs.wrapper import DistractionWrapper

DISTRACTION_TYPES = ("background", "camera", "color")


def check_distractions(
    distractions: Sequence[str], difficulty: str | None, overrides: Mapping[str, Any] | None = None
) -> tuple[str, ...]:
    """The enabled distractions in the suite's order, after checking names, difficulty and overrides.

    :param distractions: any of ``"background"``, ``"camera"``, ``"color"``.
    :param difficulty: needed unless every enabled distraction has its ``{kind}_kwargs``.
    :param overrides: ``{kind: {kind}_kwargs}`` for the kinds that were given some.
    """
    if isinstance(distractions, str):
        distractions = (distractions,)
    unknown = [d for d in distractions if d not in DISTRACTION_TYPES]
    if unknown:
        raise ValueError(f"Unknown distraction(s) {unknown}; expected any of {', '.join(DISTRACTION_TYPES)}.")
    overrides = {kind: value for kind, value in (overrides or {}).items() if value is not None}
    unused = [f"{kind}_kwargs" for kind in overrides if kind not in distractions]
    if unused:
        raise ValueError(
            f"{', '.join(unused)} given, but the distraction is not on (distractions={tuple(distractions)}); "
            "add it to distractions, or use an ID that has it."
        )
    bare = [d for d in distractions if d not in overrides]
    if bare and difficulty is None:
        raise ValueError(
            "A difficulty ('easy', 'medium' or 'hard') is needed when distractions are enabled, unless their settings "
            f"are given ({', '.join(f'{d}_kwargs' for d in bare)})."
        )
    # Keep the suite's wrapper order whatever order the caller used.
    return tuple(d for d in DISTRACTION_TYPES if d in distractions)


def _check_names(source: VideoSource, videos: list[str]) -> None:
    if isinstance(source, ProceduralVideoSource):
        valid = set(source.names("train")) | set(source.names("validation"))
        unknown = [v for v in videos if v not in valid]
        if unknown:
            raise ValueError(
                f"background_videos {unknown} are not built-in procedural videos (e.g. 'procedural-train-00'); "
                "to use DAVIS videos by name, set background_dataset_path or $DCS_DAVIS_PATH."
            )


def _background(
    domain: str, difficulty: str | None, dynamic: bool, texture_size: int, **kwargs: Any
) -> BackgroundDistraction:
    bg = options.background_options(domain, difficulty, dynamic, **kwargs)
    required = bg.videos if bg.videos is not None else select_videos(DAVIS_SPLITS[bg.split], bg.count)
    source = default_video_source(bg.dataset_path, required)
    if bg.videos is not None:
        _check_names(source, bg.videos)
    videos = bg.videos if bg.videos is not None else select_videos(source.names(bg.split), bg.count)
    return BackgroundDistraction(source, videos, bg.dynamic, bg.ground_plane_alpha, texture_size, bg.video_alpha)


def build_distraction_wrappers(
    env: dm_env.Environment,
    domain: str,
    distractions: Sequence[str],
    difficulty: str | None,
    dynamic: bool,
    camera_id: int = 0,
    split: str = "train",
    background_dataset_path: str | os.PathLike | None = None,
    background_videos: Sequence[str] | int | None = None,
    background_texture_size: int = SUITE_TEXTURE_SIZE,
    video_alpha: float = 1.0,
    background_kwargs: Mapping[str, Any] | None = None,
    camera_kwargs: Mapping[str, Any] | None = None,
    color_kwargs: Mapping[str, Any] | None = None,
) -> dm_env.Environment:
    """Wrap a dm_control environment in the requested distraction wrappers, in the suite's order.

    :param env: a dm_control ``Environment``.
    :param domain: its domain (ground-plane alpha and camera quadrant depend on it).
    :param distractions: any of ``"background"``, ``"camera"``, ``"color"``.
    :param difficulty: ``"easy"``, ``"medium"``, ``"hard"``, or ``None`` when ``*_kwargs`` give every setting.
    :param dynamic: distractions change every control step (True) or once per episode (False).
    :param camera_id: the rendered camera, moved by the camera distraction.
    :param split: ``"train"`` or ``"validation"`` video list.
    :param background_dataset_path: DAVIS ``JPEGImages/480p`` folder (default ``$DCS_DAVIS_PATH``, else built-in).
    :param background_videos: how many of the split's first videos, or an explicit list of names (with a difficulty,
        its first N are kept, as in the suite); default: the difficulty's count (easy 4, medium 8, hard all).
    :param background_texture_size: side of the skybox image (the suite: 800).
    :param video_alpha: the suite's ``video_alpha``: sky = alpha * video + (1 - alpha) * the task's own sky.
    :param background_kwargs: overrides in the suite's names: ``dataset_path``, ``dataset_videos`` (``"train"``,
        ``"val"`` or a list), ``num_videos``, ``video_alpha``, ``ground_plane_alpha``, ``dynamic``.
    :param camera_kwargs: overrides of the camera settings (``horizontal_delta``, ``vertical_delta``,
        ``max_zoom_in_percent``, ``max_zoom_out_percent``, ``roll_delta``, ``max_vel``, ``vel_std``,
        ``max_roll_vel``, ``roll_std``, ``limit_to_upper_quadrant``).
    :param color_kwargs: overrides of the color settings (``max_delta``, ``step_std``).
    :return: the outermost wrapper.
    """
    overrides = {"background": background_kwargs, "camera": camera_kwargs, "color": color_kwargs}
    distractions = check_distractions(distractions, difficulty, overrides)
    if "background" in distractions:
        background = _background(
            domain,
            difficulty,
            dynamic,
            background_texture_size,
            split=canonical_split(split),
            dataset_path=background_dataset_path,
            background_videos=background_videos,
            video_alpha=video_alpha,
            overrides=background_kwargs,
        )
        env = DistractionWrapper(env, background)
    if "camera" in distractions:
        upper = domain not in UNLIMITED_QUADRANT_DOMAINS
        settings, upper = options.camera_settings(difficulty, dynamic, camera_kwargs, upper)
        env = DistractionWrapper(env, CameraDistraction(settings, camera_id, limit_to_upper_quadrant=upper))
    if "color" in distractions:
        env = DistractionWrapper(env, ColorDistraction(options.color_settings(difficulty, dynamic, color_kwargs)))
    return env


def iter_distractions(env: dm_env.Environment) -> list[Any]:
    """The distractions of a wrapper stack, outermost first."""
    found = []
    while isinstance(env, DistractionWrapper):
        found.append(env.distraction)
        env = env._env
    return found


def make_dm_env(
    domain: str,
    task: str,
    distractions: Sequence[str] = DISTRACTION_TYPES,
    difficulty: str | None = "medium",
    dynamic: bool = False,
    *,
    pixels: bool = True,
    pixels_only: bool = True,
    height: int = 84,
    width: int = 84,
    camera_id: int | None = None,
    seed: int | None = None,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
    visualize_reward: bool = False,
    **distraction_kwargs: Any,
) -> dm_env.Environment:
    """A dm_env environment of any dm_control suite task with the suite's distractions, for dm_env-based code.

    Rendering happens at every control step (dm_control's pixel wrapper), as in the original suite; use the
    Gymnasium :class:`~distracting_envs.dcs.env.DistractingControlEnv` for the faster path with action repeat.

    :param domain: dm_control domain, e.g. ``"cheetah"``.
    :param task: dm_control task, e.g. ``"run"``.
    :param distractions: any of ``"background"``, ``"camera"``, ``"color"``.
    :param difficulty: ``"easy"``, ``"medium"`` or ``"hard"`` (``None`` if ``*_kwargs`` give every setting).
    :param dynamic: distractions change every control step.
    :param pixels: add dm_control's pixel wrapper.
    :param pixels_only: observe ``"pixels"`` alone (True) or the task's state observations and ``"pixels"``.
    :param height: rendered height.
    :param width: rendered width.
    :param camera_id: rendered camera (default: the suite's, 2 for quadruped, else 0).
    :param seed: seeds the task and every distraction (with ``task_kwargs["random"]``, that seeds the task instead).
    :param task_kwargs: arguments of the dm_control task (``time_limit``, ``random``, ...).
    :param environment_kwargs: arguments of dm_control's ``control.Environment`` (``flat_observation``, ...).
    :param visualize_reward: color the agent's materials by the reward, as in dm_control.
    :param distraction_kwargs: ``split``, ``background_dataset_path``, ``background_videos``,
        ``background_texture_size``, ``video_alpha``, ``background_kwargs``, ``camera_kwargs``, ``color_kwargs``
        (see :func:`build_distraction_wrappers`).
    """
    from dm_control.suite.wrappers import pixels as pixel_wrapper

    camera_id = default_camera_id(domain, task) if camera_id is None else camera_id
    task_random = (task_kwargs or {}).get("random")
    if task_random is not None and seed is not None:
        raise ValueError("Pass either seed= or task_kwargs['random'], not both: each seeds the task.")
    base = options.load_suite(
        domain, task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs, visualize_reward=visualize_reward
    )
    rng = np.random.default_rng(seed)
    task_seed = int(rng.integers(2**31 - 1))
    if task_random is None:
        base.task.random.seed(task_seed)
    env = build_distraction_wrappers(base, domain, distractions, difficulty, dynamic, camera_id, **distraction_kwargs)
    for distraction in iter_distractions(env):
        distraction.random = np.random.RandomState(int(rng.integers(2**31 - 1)))
    if pixels:
        env = pixel_wrapper.Wrapper(
            env, pixels_only=pixels_only, render_kwargs={"height": height, "width": width, "camera_id": camera_id}
        )
    return env
