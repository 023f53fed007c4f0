"""Difficulty settings of the Distracting Control Suite: the one table of scales and video counts.

Every number below is a function of the difficulty scale ``s`` (easy 0.1, medium 0.2, hard 0.3), as in the suite
(Stone et al., 2021; see ``dcs-reference.md`` section 2.3). In static mode every velocity and step size is zero:
each episode keeps one sample.
"""

from __future__ import annotations

import dataclasses
import math

DIFFICULTIES = ("easy", "medium", "hard")

#: Difficulty scale ``s``.
DIFFICULTY_SCALE: dict[str, float] = {"easy": 0.1, "medium": 0.2, "hard": 0.3}

#: Number of background videos per difficulty and split: the first N of the split's list, in list order.
#: ``None`` means the whole list (60 train, 30 validation).
DIFFICULTY_NUM_VIDEOS: dict[str, int | None] = {"easy": 4, "medium": 8, "hard": None}


@dataclasses.dataclass(frozen=True)
class CameraSettings:
    """Ranges and random-walk sizes of the camera distraction (angles in radians, zoom as fractions of the start radius)."""

    horizontal_delta: float
    vertical_delta: float
    max_zoom_in_percent: float
    max_zoom_out_percent: float
    roll_delta: float
    max_vel: float = 0.0
    vel_std: float = 0.0
    max_roll_vel: float = 0.0
    roll_std: float = 0.0


@dataclasses.dataclass(frozen=True)
class ColorSettings:
    """Per-channel bound and random-walk step of the color distraction (RGB in [0, 1])."""

    max_delta: float
    step_std: float = 0.0


def _check_difficulty(difficulty: str) -> float:
    if difficulty not in DIFFICULTY_SCALE:
        raise ValueError(f"Unknown difficulty {difficulty!r}; expected one of {', '.join(DIFFICULTIES)}.")
    return DIFFICULTY_SCALE[difficulty]


def camera_settings(difficulty: str, dynamic: bool) -> CameraSettings:
    """Camera distraction settings for a difficulty, static or dynamic."""
    s = _check_difficulty(difficulty)
    return CameraSettings(
        horizontal_delta=math.pi / 2 * s,
        vertical_delta=math.pi / 2 * s,
        max_zoom_in_percent=0.5 * s,
        max_zoom_out_percent=1.5 * s,
        roll_delta=math.pi / 2 * s,
        max_vel=0.4 * s if dynamic else 0.0,
        vel_std=0.1 * s if dynamic else 0.0,
        max_roll_vel=math.pi / 50 * s if dynamic else 0.0,
        roll_std=math.pi / 300 * s if dynamic else 0.0,
    )


def color_settings(difficulty: str, dynamic: bool) -> ColorSettings:
    """Color distraction settings for a difficulty, static or dynamic."""
    s = _check_difficulty(difficulty)
    return ColorSettings(max_delta=s, step_std=0.03 * s if dynamic else 0.0)


def num_videos(difficulty: str) -> int | None:
    """Number of background videos a difficulty uses (``None``: all videos of the split)."""
    _check_difficulty(difficulty)
    return DIFFICULTY_NUM_VIDEOS[difficulty]
