"""Color distraction: every material's RGB follows a clipped random walk around its original color.

Mechanics (``dcs-reference.md`` section 2.7): the original ``mat_rgba[:, :3]`` of every material is saved on the first
reset; each channel stays within ``[c - max_delta, c + max_delta]`` clipped to [0, 1]. At reset a new color is drawn
uniformly within the bounds; at each control step ``rgb = clip(rgb + N(0, 1) * step_std)`` (``step_std`` is 0 when
static). Alpha is left alone (the background distraction owns the ground plane's alpha).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from distracting_envs.dcs.difficulty import ColorSettings
from distracting_envs.dcs.wrapper import Distraction


class ColorDistraction(Distraction):
    """Random material colors.

    :param settings: bound and step size (see :func:`distracting_envs.dcs.difficulty.color_settings`).
    """

    name = "color"

    def __init__(self, settings: ColorSettings) -> None:
        super().__init__()
        self.settings = settings
        self.original_rgb: np.ndarray | None = None
        self.rgb: np.ndarray | None = None

    def reset(self, physics: Any) -> None:
        model = physics.model
        if self.original_rgb is None:
            self.original_rgb = model.mat_rgba[:, :3].copy()
        self._low = np.clip(self.original_rgb - self.settings.max_delta, 0.0, 1.0)
        self._high = np.clip(self.original_rgb + self.settings.max_delta, 0.0, 1.0)
        self.rgb = self.random.uniform(self._low, self._high)
        model.mat_rgba[:, :3] = self.rgb

    def step(self, physics: Any) -> None:
        if self.settings.step_std == 0.0:
            return
        assert self.rgb is not None, "reset() draws the first color"
        step = self.random.randn(*self.rgb.shape) * self.settings.step_std
        self.rgb = np.clip(self.rgb + step, self._low, self._high)
        physics.model.mat_rgba[:, :3] = self.rgb

    def state(self) -> dict[str, Any]:
        assert self.rgb is not None and self.original_rgb is not None, "reset() draws the first color"
        return {"color_offset": (self.rgb - self.original_rgb).astype(np.float32)}
