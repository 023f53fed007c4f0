"""Color distraction: random colors for geoms, materials and textures, and random material reflectance.

Re-implements robosuite's ``TextureModder`` with its default (CoRe's) arguments on the mujoco 3 API, where robosuite
1.5.2's version fails (``robosuite-door.md`` section 4):

* a geom that shows its own ``rgba`` (no material, or an rgba other than MuJoCo's default grey, which would otherwise
  defer to the material) gets ``0.8 * default + 0.2 * uniform`` per RGB channel;
* a material without a texture gets the same perturbation of its ``rgba``; every material's specular, shininess and
  reflectance get ``0.7 * default + 0.3 * uniform``;
* a texture used by those materials gets a random pattern (a flat color, a checkerboard, a gradient or noise between
  two random colors) blended 20 % into its original pixels. The caller must upload these textures to the render
  context (:attr:`ColorDistraction.changed_textures`); each distinct texture is listed once.

``recolor_textures=False`` tints textured materials through their ``rgba`` instead (MuJoCo multiplies the texture by
it), which needs no upload and makes resets much cheaper, at the price of plain tints instead of patterns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from distracting_envs.robosuite.distractions import resolve_ids

#: MuJoCo's default geom rgba: a geom with this color and a material is drawn in the material's color.
_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
#: Pattern families, as robosuite's ``texture_variations``.
TEXTURE_PATTERNS = ("rgb", "checker", "noise", "gradient")
_MATERIAL_SCALARS = ("mat_specular", "mat_shininess", "mat_reflectance")


class ColorDistraction:
    """Perturb the colors of some geoms, their materials and their textures around the defaults.

    :param model: the model to edit in place; its current values become the defaults.
    :param geom_names: geoms whose colors (and whose materials and textures) are perturbed; ``None`` for all.
    :param rgb_interpolation: weight of the random color in geom and material colors.
    :param material_interpolation: weight of the random value in material specular, shininess and reflectance.
    :param texture_interpolation: weight of the random pattern in texture pixels.
    :param recolor_textures: draw patterns into the textures (needs uploads); ``False`` tints textured materials.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geom_names: Sequence[str] | None = None,
        rgb_interpolation: float = 0.2,
        material_interpolation: float = 0.3,
        texture_interpolation: float = 0.2,
        recolor_textures: bool = True,
    ) -> None:
        for name, value in (
            ("rgb_interpolation", rgb_interpolation),
            ("material_interpolation", material_interpolation),
            ("texture_interpolation", texture_interpolation),
        ):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}.")
        self.model = model
        self.rgb_interpolation = float(rgb_interpolation)
        self.material_interpolation = float(material_interpolation)
        self.texture_interpolation = float(texture_interpolation)
        self.recolor_textures = bool(recolor_textures)

        geom_ids = resolve_ids(model, mujoco.mjtObj.mjOBJ_GEOM, geom_names, model.ngeom)
        matids = model.geom_matid[geom_ids]
        own_color = (matids < 0) | np.any(model.geom_rgba[geom_ids] != _DEFAULT_GEOM_RGBA, axis=1)
        self.geom_ids = geom_ids[own_color]
        self.material_ids = np.unique(matids[matids >= 0])
        texids = model.mat_texid[self.material_ids, int(mujoco.mjtTextureRole.mjTEXROLE_RGB)]
        textured = texids >= 0
        self.texture_ids = np.unique(texids[textured]) if self.recolor_textures else np.array([], dtype=int)
        # Materials whose rgba is perturbed: the untextured ones, and the textured ones when textures stay as they are.
        self.tinted_material_ids = self.material_ids if not self.recolor_textures else self.material_ids[~textured]

        self._default_geom_rgba = model.geom_rgba[self.geom_ids].copy()
        self._default_mat_rgba = model.mat_rgba[self.tinted_material_ids].copy()
        self._default_mat_scalars = {f: getattr(model, f)[self.material_ids].copy() for f in _MATERIAL_SCALARS}
        self._default_textures = {int(t): self._texture_view(int(t)).copy() for t in self.texture_ids}
        #: The pattern family (a :data:`TEXTURE_PATTERNS` name) last drawn into each recolored texture.
        self.texture_patterns: tuple[str, ...] = ()

    @property
    def changed_textures(self) -> tuple[int, ...]:
        return tuple(int(t) for t in self.texture_ids)

    def _texture_view(self, tex_id: int) -> np.ndarray:
        """The RGB channels of one texture in ``mjModel.tex_data``, as a writable (height, width, 3) view."""
        m = self.model
        height, width, channels = int(m.tex_height[tex_id]), int(m.tex_width[tex_id]), int(m.tex_nchannel[tex_id])
        start = int(m.tex_adr[tex_id])
        pixels = m.tex_data[start : start + height * width * channels].reshape(height, width, channels)
        return pixels[..., :3]

    def state(self) -> dict[str, Any]:
        """The current colors: ``color_geom_rgb`` (n geoms, 3) and ``color_material_rgb`` (n tinted materials, 3) in
        [0, 1], ``color_material_reflectance`` (n materials,), and ``color_texture_patterns``, the pattern family
        drawn into each recolored texture (empty with ``recolor_textures=False``, or before the first sample)."""
        return {
            "color_geom_rgb": self.model.geom_rgba[self.geom_ids, :3].astype(np.float32),
            "color_material_rgb": self.model.mat_rgba[self.tinted_material_ids, :3].astype(np.float32),
            "color_material_reflectance": self.model.mat_reflectance[self.material_ids].astype(np.float32),
            "color_texture_patterns": self.texture_patterns,
        }

    def sample(self, rng: np.random.Generator) -> None:
        """Write new colors, drawn around the defaults.

        :param rng: the generator to draw from.
        """
        m = self.model
        a = self.rgb_interpolation
        geom_rgb = self._default_geom_rgba[:, :3]
        m.geom_rgba[self.geom_ids, :3] = (1 - a) * geom_rgb + a * rng.uniform(size=geom_rgb.shape)
        mat_rgb = self._default_mat_rgba[:, :3]
        m.mat_rgba[self.tinted_material_ids, :3] = (1 - a) * mat_rgb + a * rng.uniform(size=mat_rgb.shape)
        b = self.material_interpolation
        for field, default in self._default_mat_scalars.items():
            getattr(m, field)[self.material_ids] = (1 - b) * default + b * rng.uniform(size=default.shape)
        c = self.texture_interpolation
        patterns = []
        for tex_id, default in self._default_textures.items():
            kind, pattern = _random_pattern(rng, default.shape[0], default.shape[1])
            patterns.append(kind)
            # In place on one float32 buffer: the Door textures hold about 7 M texels.
            blended = default.astype(np.float32)
            blended *= 1 - c
            blended += c * pattern
            np.rint(blended, out=blended)
            self._texture_view(tex_id)[...] = blended
        self.texture_patterns = tuple(patterns)

    def restore(self) -> None:
        """Write the default colors back."""
        m = self.model
        m.geom_rgba[self.geom_ids] = self._default_geom_rgba
        m.mat_rgba[self.tinted_material_ids] = self._default_mat_rgba
        for field, default in self._default_mat_scalars.items():
            getattr(m, field)[self.material_ids] = default
        for tex_id, default in self._default_textures.items():
            self._texture_view(tex_id)[...] = default
        self.texture_patterns = ()


def _random_pattern(rng: np.random.Generator, height: int, width: int) -> tuple[str, np.ndarray]:
    """One pattern family and its pattern in [0, 255], broadcastable to (height, width, 3): a flat color,
    checkerboard, gradient or noise."""
    kind = str(TEXTURE_PATTERNS[rng.integers(len(TEXTURE_PATTERNS))])
    first, second = rng.uniform(0.0, 255.0, size=(2, 3)).astype(np.float32)
    if kind == "rgb":
        return kind, first
    if kind == "checker":
        # Square cells sized from the width, so the six stacked faces of a cube texture get the same board.
        cell = max(1, width // int(rng.integers(2, 17)))
        rows = (np.arange(height) // cell)[:, None, None]
        cols = (np.arange(width) // cell)[None, :, None]
        return kind, np.where((rows + cols) % 2 == 0, first, second)
    if kind == "gradient":
        vertical = rng.uniform() < 0.5
        weight = np.linspace(0.0, 1.0, height if vertical else width, dtype=np.float32)
        weight = weight[:, None, None] if vertical else weight[None, :, None]
    else:  # noise
        weight = rng.random((height, width, 1), dtype=np.float32)
    return kind, first + weight * (second - first)
