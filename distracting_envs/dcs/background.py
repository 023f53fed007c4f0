"""Background distraction: a video on the skybox, as in the Distracting Control Suite.

Mechanics (``dcs-reference.md`` section 2.5): texture 0 must be the skybox. Its height is set equal to its width, so
MuJoCo uploads the same square image to all six cube faces; the background is therefore a cube map that moves
consistently with the camera, not a pasted image. At every reset one video is drawn uniformly from the first N of the
split; a static background shows one uniformly drawn frame for the whole episode, a dynamic one starts at a random
frame and direction and plays back and forth ("ping-pong"), one video frame per physics control step. The ground
plane (material ``grid``) gets the domain's alpha, so the video shows through or above it.

The suite uploads an 800×800 texture at every step, which costs ~25 ms in software GL. ``texture_size`` may be set
lower; the upload is also deferred until a frame is about to be rendered (:meth:`BackgroundDistraction.sync`), so an
agent step with action repeat k uploads once, not k times.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import mujoco
import numpy as np

from distracting_envs.dcs.background_sources import VideoSource
from distracting_envs.dcs.wrapper import Distraction

#: The suite's skybox texture size.
SUITE_TEXTURE_SIZE = 800


class BackgroundDistraction(Distraction):
    """Video frames on the skybox.

    :param source: where the videos come from (DAVIS folder or built-in procedural videos).
    :param video_names: the videos to draw from (the first N of a split's list).
    :param dynamic: play the video (True) or show one frame per episode (False).
    :param ground_plane_alpha: alpha given to the ``grid`` material.
    :param texture_size: side of the square skybox image; the suite uses 800.
    :param video_alpha: the suite's ``video_alpha``: each frame is ``alpha * video + (1 - alpha) * sky``, where sky is
        the first face of the task's own skybox (the suite's formula, truncated to uint8).
    """

    name = "background"

    def __init__(
        self,
        source: VideoSource,
        video_names: Sequence[str],
        dynamic: bool,
        ground_plane_alpha: float,
        texture_size: int = SUITE_TEXTURE_SIZE,
        video_alpha: float = 1.0,
    ) -> None:
        super().__init__()
        if not 0.0 <= video_alpha <= 1.0:
            raise ValueError(f"video_alpha must be in [0, 1], got {video_alpha!r}.")
        self.video_alpha = float(video_alpha)
        self._dimmed_sky: np.ndarray | None = None  # (1 - alpha) * the original sky, once known
        if not video_names:
            raise ValueError("The background distraction needs at least one video.")
        if not 1 <= texture_size <= SUITE_TEXTURE_SIZE:
            raise ValueError(f"texture_size must be in [1, {SUITE_TEXTURE_SIZE}], got {texture_size}.")
        self.source = source
        self.video_names = list(video_names)
        self.dynamic = dynamic
        self.ground_plane_alpha = ground_plane_alpha
        self.texture_size = int(texture_size)
        self._frames: np.ndarray | None = None
        self.video = ""
        self.frame_index = 0  # index into the loaded frames
        self.video_frame = 0  # frame number within the video file list
        self.direction = 1
        self._uploaded: tuple[str, int] | None = None
        #: Upload immediately after every change (dm_env use) or only in :meth:`sync` (Gymnasium fast path).
        self.defer_upload = False

    def reset(self, physics: Any) -> None:
        _check_skybox(physics)
        if self.video_alpha < 1.0 and self._dimmed_sky is None:
            # Read before the first upload overwrites it (the suite reads the texture at every reset, so from its
            # second episode on it blends with the previous video frame; here it is always the task's sky).
            self._dimmed_sky = (1.0 - self.video_alpha) * _original_sky(physics, self.texture_size)
        if "grid" in _material_names(physics):
            physics.named.model.mat_rgba["grid", 3] = self.ground_plane_alpha
        self.video = self.video_names[self.random.randint(len(self.video_names))]
        frames = self.source.load(self.video, self.texture_size)
        if self.dynamic:
            self._frames = frames
            self.frame_index = self.random.randint(len(frames))
        else:
            chosen = self.random.randint(len(frames))
            self._frames = frames[chosen : chosen + 1]
            self.frame_index = 0
        self._frame_offset = 0 if self.dynamic else chosen
        self.direction = 1 if self.random.rand() < 0.5 else -1
        self._uploaded = None
        self._changed(physics)

    def step(self, physics: Any) -> None:
        if not self.dynamic:
            return
        assert self._frames is not None, "reset() loads the frames"
        n = len(self._frames)
        self.frame_index += self.direction
        # The suite's clamps: frame 0 is shown once at the lower turn, the last frame twice at the upper one.
        if self.frame_index <= 0:
            self.frame_index, self.direction = 0, 1
        if self.frame_index >= n:
            self.frame_index, self.direction = n - 1, -1
        self._changed(physics)

    def _changed(self, physics: Any) -> None:
        self.video_frame = self._frame_offset + self.frame_index
        if not self.defer_upload:
            self.sync(physics)

    def sync(self, physics: Any) -> None:
        """Write the current frame into the skybox texture and upload it, if it is not already shown."""
        shown = (self.video, self.video_frame)
        if self._uploaded == shown:
            return
        size = self.texture_size
        model = physics.model
        model.tex_width[0] = size
        model.tex_height[0] = size  # height == width: MuJoCo puts this one image on all six faces
        adr = model.tex_adr[0]
        assert self._frames is not None, "reset() loads the frames"
        image = self._frames[self.frame_index]
        if self._dimmed_sky is not None:
            image = (self._dimmed_sky + self.video_alpha * image).astype(np.uint8)
        model.tex_data[adr : adr + size * size * 3] = image.reshape(-1)
        contexts = physics.contexts  # creates the render contexts on first use
        with contexts.gl.make_current() as ctx:
            ctx.call(mujoco.mjr_uploadTexture, model.ptr, contexts.mujoco.ptr, 0)
        self._uploaded = shown

    def state(self) -> dict[str, Any]:
        return {"background_video": self.video, "background_frame": int(self.video_frame)}


def _original_sky(physics: Any, size: int) -> np.ndarray:
    """The first face of the skybox as the model built it, resized to ``size`` × ``size`` (float32 RGB)."""
    model = physics.model
    width, adr = int(model.tex_width[0]), int(model.tex_adr[0])
    face = model.tex_data[adr : adr + width * width * 3].reshape(width, width, 3)
    return cv2.resize(face, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)


def _material_names(physics: Any) -> list[str]:
    model = physics.model
    return [model.id2name(i, "material") for i in range(model.nmat)]


def _check_skybox(physics: Any) -> None:
    model = physics.model
    if model.ntex == 0 or model.tex_type[0] != mujoco.mjtTexture.mjTEXTURE_SKYBOX or model.tex_nchannel[0] != 3:
        first = model.id2name(0, "texture") if model.ntex else "<none>"
        raise ValueError(
            "The background distraction draws on texture 0, which must be an RGB skybox; this model's texture 0 is "
            f"{first!r}. Domains built like the standard suite (common/skybox.xml first) work; e.g. fish does not."
        )
    capacity = (model.tex_adr[1] if model.ntex > 1 else model.tex_data.size) - model.tex_adr[0]
    if capacity < 3 * SUITE_TEXTURE_SIZE**2:
        raise ValueError("The skybox texture holds fewer bytes than the 800×800 RGB image the background writes.")
