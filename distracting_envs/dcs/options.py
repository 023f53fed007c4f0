"""The Distracting Control Suite's own ``suite.load`` options, resolved the way the suite resolves them.

* ``task_kwargs``, ``environment_kwargs`` and ``visualize_reward`` go to ``dm_control.suite.load``;
* ``background_kwargs``, ``camera_kwargs`` and ``color_kwargs`` overwrite the settings a difficulty gives, key by key,
  in the suite's names (``num_videos``, ``video_alpha``, ``max_delta``, ...); a distraction whose settings are given
  in full needs no difficulty;
* an explicit list of background videos with a difficulty keeps the difficulty's first N (the suite's
  ``video_paths[:num_videos]``), and a shorter list is an error.

Seeds are not accepted here: ``reset(seed=...)`` (or ``make_dm_env(seed=...)``) seeds every distraction.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import dm_env
from dm_control import suite
from dm_control.rl import control

from distracting_envs.dcs import difficulty as difficulty_table
from distracting_envs.dcs.difficulty import CameraSettings, ColorSettings
from distracting_envs.dcs.tasks import ground_plane_alpha
from distracting_envs.dcs.videos import canonical_split

#: Keys of ``background_kwargs`` (the suite's background wrapper arguments this package implements).
BACKGROUND_KEYS = ("dataset_path", "dataset_videos", "num_videos", "video_alpha", "ground_plane_alpha", "dynamic")
CAMERA_KEYS = tuple(f.name for f in dataclasses.fields(CameraSettings)) + ("limit_to_upper_quadrant",)
COLOR_KEYS = tuple(f.name for f in dataclasses.fields(ColorSettings))
_NOT_HERE = {
    "seed": "seeds come from reset(seed=...) (make_dm_env: seed=), one stream per distraction",
    "camera_id": "the moved camera is the rendered one: pass camera_id=",
    "shuffle_buffer_size": "frame shuffling across videos is not implemented (suite.load never turns it on)",
}


@dataclasses.dataclass(frozen=True)
class BackgroundOptions:
    """Where the background videos come from and how they are shown, after overrides."""

    dataset_path: str | os.PathLike | None
    split: str
    #: An explicit list of names (already cut to the difficulty's first N), or ``None`` for the split's list.
    videos: list[str] | None
    #: How many of the split's first videos (``None``: all); unused with an explicit list.
    count: int | None
    video_alpha: float
    ground_plane_alpha: float
    dynamic: bool


def _check_keys(name: str, overrides: Mapping[str, Any], accepted: Sequence[str]) -> dict[str, Any]:
    if not isinstance(overrides, Mapping):
        raise ValueError(f"{name} must be a dict, got {overrides!r}.")
    for key in overrides:
        if key in _NOT_HERE and not (key == "shuffle_buffer_size" and overrides[key] is None):
            raise ValueError(f"{name}[{key!r}] is not accepted: {_NOT_HERE[key]}.")
        if key not in accepted and key not in _NOT_HERE:
            raise ValueError(f"Unknown {name} key {key!r}; accepted: {', '.join(accepted)}.")
    return {k: v for k, v in overrides.items() if k in accepted}


def _settings(cls: type, name: str, base: Any, overrides: dict[str, Any]) -> Any:
    values = dataclasses.asdict(base) if base is not None else {}
    values.update(overrides)
    required = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    missing = [k for k in required if k not in values]
    if missing:
        raise ValueError(f"Without a difficulty, {name} must give {', '.join(missing)} (or pass a difficulty).")
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name}[{key!r}] must be a finite number >= 0, got {value!r}.")
    return cls(**values)


def camera_settings(
    difficulty: str | None, dynamic: bool, overrides: Mapping[str, Any] | None, default_upper_quadrant: bool
) -> tuple[CameraSettings, bool]:
    """The camera distraction's settings and ``limit_to_upper_quadrant``, the difficulty's overwritten by ``overrides``.

    :param difficulty: ``"easy"``, ``"medium"``, ``"hard"`` or ``None`` (then ``overrides`` must give every range).
    :param dynamic: whether the difficulty's velocities are used (static: zero).
    :param overrides: ``camera_kwargs``, in the suite's names.
    :param default_upper_quadrant: the domain's ``limit_to_upper_quadrant``.
    """
    overrides = _check_keys("camera_kwargs", overrides or {}, CAMERA_KEYS)
    upper = bool(overrides.pop("limit_to_upper_quadrant", default_upper_quadrant))
    base = difficulty_table.camera_settings(difficulty, dynamic) if difficulty else None
    return _settings(CameraSettings, "camera_kwargs", base, overrides), upper


def color_settings(difficulty: str | None, dynamic: bool, overrides: Mapping[str, Any] | None) -> ColorSettings:
    """The color distraction's settings, the difficulty's overwritten by ``overrides`` (``color_kwargs``)."""
    overrides = _check_keys("color_kwargs", overrides or {}, COLOR_KEYS)
    base = difficulty_table.color_settings(difficulty, dynamic) if difficulty else None
    return _settings(ColorSettings, "color_kwargs", base, overrides)


def background_options(
    domain: str,
    difficulty: str | None,
    dynamic: bool,
    split: str,
    dataset_path: str | os.PathLike | None,
    background_videos: Sequence[str] | int | None,
    video_alpha: float,
    overrides: Mapping[str, Any] | None,
) -> BackgroundOptions:
    """Resolve the background settings as the suite does: difficulty first, then ``background_kwargs``.

    :param domain: the dm_control domain (its ground-plane alpha).
    :param difficulty: gives the number of videos (easy 4, medium 8, hard all); ``None``: all of the list.
    :param dynamic: play the videos (overridable by ``background_kwargs["dynamic"]``).
    :param split: ``"train"`` or ``"validation"`` list (``dataset_videos="train"/"val"`` overrides it).
    :param dataset_path: DAVIS folder (``dataset_path`` overrides it).
    :param background_videos: a count of the split's first videos, or an explicit list of names.
    :param video_alpha: weight of the video against the task's own sky, in [0, 1].
    :param overrides: ``background_kwargs``, in the suite's names.
    """
    overrides = _check_keys("background_kwargs", overrides or {}, BACKGROUND_KEYS)
    videos = overrides.get("dataset_videos", None)
    if isinstance(videos, str):
        split, videos = canonical_split(videos), None
    elif videos is None and (not isinstance(background_videos, int) or isinstance(background_videos, bool)):
        videos = background_videos
    count = difficulty_table.num_videos(difficulty) if difficulty else None
    if isinstance(background_videos, int) and not isinstance(background_videos, bool):
        count = background_videos
    count = overrides.get("num_videos", count)
    if videos is not None:
        if isinstance(videos, str) or not isinstance(videos, Sequence) or not videos:
            raise ValueError(f"background_videos must be a count or a non-empty list of video names; got {videos!r}.")
        videos = list(videos)
        if count is not None and not 1 <= count <= len(videos):
            source = f"difficulty {difficulty!r}" if "num_videos" not in overrides and difficulty else "num_videos"
            raise ValueError(
                f"background_videos lists {len(videos)} video(s), but {source} uses the first {count} of the list "
                f"(as the suite does): give at least {count} names, or a count of the split's first videos."
            )
        videos = videos[:count]
    alpha = float(overrides.get("video_alpha", video_alpha))
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"video_alpha must be in [0, 1], got {alpha!r}.")
    return BackgroundOptions(
        dataset_path=overrides.get("dataset_path", dataset_path),
        split=split,
        videos=videos,
        count=count,
        video_alpha=alpha,
        ground_plane_alpha=float(overrides.get("ground_plane_alpha", ground_plane_alpha(domain))),
        dynamic=bool(overrides.get("dynamic", dynamic)),
    )


def load_suite(
    domain: str,
    task: str,
    *,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
    visualize_reward: bool = False,
) -> dm_env.Environment:
    """``dm_control.suite.load`` with errors that name the task and the options it takes.

    :param domain: dm_control domain.
    :param task: dm_control task.
    :param task_kwargs: the task function's arguments (``time_limit``, ``random``, task-specific ones).
    :param environment_kwargs: ``control.Environment`` arguments (``n_sub_steps``, ``flat_observation``, ...).
    :param visualize_reward: color the model's ``self`` materials by the reward (dm_control's option).
    """
    if (domain, task) not in suite.ALL_TASKS:
        known = ", ".join(f"{d}-{t}" for d, t in suite.ALL_TASKS)
        raise ValueError(f"Unknown dm_control task {domain}-{task}; available: {known}.")
    task_kwargs, environment_kwargs = dict(task_kwargs or {}), dict(environment_kwargs or {})
    task_params = set(inspect.signature(importlib.import_module(f"dm_control.suite.{domain}").SUITE[task]).parameters)
    task_params.discard("environment_kwargs")
    env_params = set(inspect.signature(control.Environment.__init__).parameters) - {"self", "physics", "task"}
    for name, given, accepted in (
        ("task_kwargs", task_kwargs, task_params),
        ("environment_kwargs", environment_kwargs, env_params),
    ):
        unknown = sorted(set(given) - accepted)
        if unknown:
            raise ValueError(
                f"{name} {unknown} are not options of dm_control's {domain}-{task}; "
                f"accepted: {', '.join(sorted(accepted))}."
            )
    try:
        return suite.load(
            domain,
            task,
            task_kwargs=task_kwargs,
            environment_kwargs=environment_kwargs or None,
            visualize_reward=bool(visualize_reward),
        )
    except TypeError as error:  # e.g. an environment_kwargs key this task already sets itself
        raise ValueError(
            f"dm_control's {domain}-{task} refused task_kwargs={task_kwargs} / "
            f"environment_kwargs={environment_kwargs}: {error}"
        ) from None
