"""The DAVIS 2017 folder layout: checking a real one, and writing small synthetic ones for tests and benchmarks."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

import cv2
import numpy as np

from distracting_envs.dcs.background_sources import generate_video
from distracting_envs.dcs.videos import DAVIS_SPLITS

#: DAVIS 480p frames are 480 rows high and (for most videos) 854 wide.
DAVIS_FRAME_SHAPE = (480, 854)


@dataclasses.dataclass
class DavisReport:
    """What :func:`check_davis` found: frame counts of present videos and the missing ones, per split."""

    path: str
    frames: dict[str, int]
    missing: dict[str, list[str]]
    empty: list[str]

    @property
    def complete(self) -> bool:
        return not any(self.missing.values()) and not self.empty

    def format(self) -> str:
        lines = [f"DAVIS folder: {self.path}"]
        for split, names in DAVIS_SPLITS.items():
            present = [n for n in names if n in self.frames]
            counts = [self.frames[n] for n in present]
            summary = f"{len(present)}/{len(names)} videos present"
            if counts:
                summary += f", {sum(counts)} frames (min {min(counts)}, max {max(counts)} per video)"
            lines.append(f"  {split}: {summary}")
            if self.missing[split]:
                lines.append(f"    missing: {', '.join(self.missing[split])}")
        if self.empty:
            lines.append(f"  folders without .jpg frames: {', '.join(self.empty)}")
        lines.append("  OK: every train and validation video is present." if self.complete else "  INCOMPLETE")
        return "\n".join(lines)


def check_davis(path: str | os.PathLike) -> DavisReport:
    """Check a DAVIS ``JPEGImages/480p`` folder for the 60 train and 30 validation videos.

    :raises FileNotFoundError: if the folder does not exist.
    """
    path = os.path.abspath(os.path.expanduser(os.fspath(path)))
    if not os.path.isdir(path):
        raise FileNotFoundError(f"DAVIS path {path!r} does not exist or is not a folder.")
    frames, empty = {}, []
    for split_names in DAVIS_SPLITS.values():
        for name in split_names:
            folder = os.path.join(path, name)
            if os.path.isdir(folder):
                count = sum(f.lower().endswith((".jpg", ".jpeg")) for f in os.listdir(folder))
                if count:
                    frames[name] = count
                else:
                    empty.append(name)
    missing = {split: [n for n in names if n not in frames and n not in empty] for split, names in DAVIS_SPLITS.items()}
    return DavisReport(path, frames, missing, empty)


def write_synthetic_davis(
    path: str | os.PathLike,
    videos: Sequence[str],
    num_frames: int = 10,
    frame_shape: tuple[int, int] = DAVIS_FRAME_SHAPE,
    seed: int = 0,
    quality: int = 90,
) -> str:
    """Write JPEG videos in the DAVIS layout (``<path>/<video>/00000.jpg``, ...) for tests and benchmarks.

    The frames are procedural videos (see :func:`~distracting_envs.dcs.background_sources.generate_video`) resized to
    ``frame_shape``; they are not DAVIS content.
    """
    path = os.fspath(path)
    height, width = frame_shape
    for index, name in enumerate(videos):
        folder = os.path.join(path, name)
        os.makedirs(folder, exist_ok=True)
        frames = generate_video(np.random.default_rng([seed, index]), max(64, min(512, height)))[:num_frames]
        for t, frame in enumerate(frames):
            image = cv2.resize(frame, (width, height), interpolation=cv2.INTER_CUBIC)
            cv2.imwrite(
                os.path.join(folder, f"{t:05d}.jpg"),
                cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, quality],
            )
    return path
