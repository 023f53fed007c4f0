"""Static visual distractions for a MuJoCo model: the common interface and their composition.

Each distraction (``color.py``, ``lighting.py``, ``camera.py``) snapshots the model values it owns when it is built,
and :meth:`Distraction.sample` overwrites them with a perturbation *of those defaults* drawn from the generator it is
given. Sampling never compounds over episodes, and only touches ``mjModel`` fields, so it needs no rendering and no
robosuite (the unit tests use a tiny model). What must happen around it (``mj_forward`` so camera and light poses reach
``mjData``, texture uploads to the GL context) is the caller's job.

The distractions are robosuite's ``DomainRandomizationWrapper`` arguments of the CoRe setting re-implemented on the
mujoco 3 API (robosuite 1.5.2's color modder is broken there, see ``robosuite-door.md`` section 4).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any, Protocol

import mujoco
import numpy as np


class Distraction(Protocol):
    """A static distraction: resampled at each reset, constant during the episode."""

    def sample(self, rng: np.random.Generator) -> None:
        """Write a new perturbation of the default model values into the model."""

    def restore(self) -> None:
        """Write the default model values back into the model."""

    @property
    def changed_textures(self) -> tuple[int, ...]:
        """Texture ids whose pixels changed in ``mjModel.tex_data`` and must be re-uploaded before rendering."""

    def state(self) -> dict[str, Any]:
        """The current values this distraction owns, for ``info`` (copies, safe to keep)."""


class StaticDistractions:
    """Several distractions sampled together, each from its own generator stream.

    One stream per distraction keeps them independent: with the same seed, the color-lighting and
    color-lighting-camera settings draw the same colors and lights.

    :param distractions: name -> distraction, sampled in this order.
    """

    def __init__(self, distractions: dict[str, Distraction]) -> None:
        self.distractions = dict(distractions)
        self._rngs: dict[str, np.random.Generator] = {}

    def seed(self, seed_sequence: np.random.SeedSequence) -> None:
        """Give every distraction a fresh generator, a child of ``seed_sequence`` keyed by the distraction's name.

        :param seed_sequence: the root of the distraction streams.
        """
        # Keyed by name, not by position, so adding a distraction to a setting does not shift the others' streams.
        root = seed_sequence
        self._rngs = {
            name: np.random.default_rng(
                np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, zlib.crc32(name.encode())))
            )
            for name in self.distractions
        }

    def sample(self) -> tuple[int, ...]:
        """Sample every distraction; return the texture ids to re-upload."""
        if set(self._rngs) != set(self.distractions):
            raise RuntimeError("StaticDistractions.seed() must be called before sample().")
        textures: set[int] = set()
        for name, distraction in self.distractions.items():
            distraction.sample(self._rngs[name])
            textures.update(distraction.changed_textures)
        return tuple(sorted(textures))

    def restore(self) -> tuple[int, ...]:
        """Restore every default; return the texture ids to re-upload."""
        textures: set[int] = set()
        for distraction in self.distractions.values():
            distraction.restore()
            textures.update(distraction.changed_textures)
        return tuple(sorted(textures))

    def state(self) -> dict[str, Any]:
        """Every distraction's current values, in one dict (the keys are prefixed by kind, so they never clash)."""
        state: dict[str, Any] = {}
        for distraction in self.distractions.values():
            state.update(distraction.state())
        return state

    def __bool__(self) -> bool:
        return bool(self.distractions)


def random_rotation_quat(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    """A rotation about a uniformly random axis by an angle uniform in ``[0, max_angle]`` (radians), as a wxyz quat."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.0, max_angle)
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    return quat


def check_non_negative(**ranges: float) -> None:
    """Raise a ValueError naming the first range that is negative."""
    for name, value in ranges.items():
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value}.")


def resolve_ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: Sequence[str] | None, count: int) -> np.ndarray:
    """Ids of the named objects of one type (all ``count`` of them for ``None``), with a clear error on a bad name."""
    if names is None:
        return np.arange(count)
    ids = []
    for name in names:
        obj_id = mujoco.mj_name2id(model, obj, name)
        if obj_id < 0:
            raise ValueError(f"The model has no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r}.")
        ids.append(obj_id)
    return np.asarray(ids, dtype=int)
