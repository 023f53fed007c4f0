"""Lighting distraction: random position, direction, color and on/off state of the scene's lights.

The ranges are robosuite's ``DEFAULT_LIGHTING_ARGS``, which CoRe used: position uniform within +-0.1 per axis, the
direction rotated about a random axis by up to 0.35 rad, diffuse/specular/ambient colors offset within +-0.1 per
channel (which tints the light), and each light on with probability 0.5. The Door scene has a single light, so about
half of its episodes are lit only by the (unchanged) headlight and look dark: that is the reference setting.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from distracting_envs.robosuite.distractions import check_non_negative, random_rotation_quat, resolve_ids

_COLOR_FIELDS = ("light_diffuse", "light_specular", "light_ambient")


class LightingDistraction:
    """Perturb some lights around their defaults.

    :param model: the model to edit in place; its current light values become the defaults.
    :param light_names: lights to perturb; ``None`` for all of them (the headlight is not a model light).
    :param position_range: half-width of the uniform offset on each axis of ``light_pos``.
    :param direction_angle: largest rotation (rad) of ``light_dir`` about a uniformly random axis.
    :param color_range: half-width of the uniform offset of each diffuse/specular/ambient channel (clipped to [0, 1]).
    :param active_probability: probability that a light is on in an episode; 1 keeps every light on.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        light_names: Sequence[str] | None = None,
        position_range: float = 0.1,
        direction_angle: float = 0.35,
        color_range: float = 0.1,
        active_probability: float = 0.5,
    ) -> None:
        if not 0.0 <= active_probability <= 1.0:
            raise ValueError(f"active_probability must be in [0, 1], got {active_probability}.")
        check_non_negative(position_range=position_range, direction_angle=direction_angle, color_range=color_range)
        self.model = model
        self.light_ids = resolve_ids(model, mujoco.mjtObj.mjOBJ_LIGHT, light_names, model.nlight)
        self.position_range = float(position_range)
        self.direction_angle = float(direction_angle)
        self.color_range = float(color_range)
        self.active_probability = float(active_probability)
        self._defaults = {
            field: getattr(model, field)[self.light_ids].copy()
            for field in ("light_pos", "light_dir", "light_active", *_COLOR_FIELDS)
        }

    @property
    def changed_textures(self) -> tuple[int, ...]:
        return ()

    def state(self) -> dict[str, np.ndarray]:
        """The perturbed lights' position and direction (n, 3), diffuse/specular/ambient colors (n, 3) and on/off
        state (n,), as ``light_pos``, ``light_dir``, ``light_diffuse``, ``light_specular``, ``light_ambient`` and
        ``light_active`` (MuJoCo's field names)."""
        ids = self.light_ids
        fields = ("light_pos", "light_dir", *_COLOR_FIELDS)
        state = {field: getattr(self.model, field)[ids].astype(np.float32) for field in fields}
        state["light_active"] = self.model.light_active[ids].astype(bool)
        return state

    def sample(self, rng: np.random.Generator) -> None:
        """Write new light values, drawn around the defaults.

        :param rng: the generator to draw from.
        """
        m, d = self.model, self._defaults
        rotated = np.empty(3)
        for i, light_id in enumerate(self.light_ids):
            m.light_pos[light_id] = d["light_pos"][i] + rng.uniform(-self.position_range, self.position_range, 3)
            mujoco.mju_rotVecQuat(rotated, d["light_dir"][i], random_rotation_quat(rng, self.direction_angle))
            m.light_dir[light_id] = rotated
            for field in _COLOR_FIELDS:
                offset = rng.uniform(-self.color_range, self.color_range, 3)
                getattr(m, field)[light_id] = np.clip(d[field][i] + offset, 0.0, 1.0)
            m.light_active[light_id] = rng.uniform() < self.active_probability

    def restore(self) -> None:
        """Write the default light values back."""
        for field, value in self._defaults.items():
            getattr(self.model, field)[self.light_ids] = value
