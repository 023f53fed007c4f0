"""Build robosuite's Door task the way CoRe ran it, on robosuite 1.5.2, quietly and with an optional fast renderer.

This is the only module that imports robosuite. ``import distracting_envs`` stays light because the registry only
reads ``settings.py``; robosuite (about 1 s to import) is loaded when a door environment is first constructed.
"""

from __future__ import annotations

import logging

import mujoco
import numpy as np

from distracting_envs._headless import set_headless_default

#: robosuite's logger; it warns on every import (no private macro file, no robosuite_models, no mink) and on every
#: construction (controller config, unused body parts), all harmless for the door task.
_ROBOSUITE_LOGGER = "robosuite_logs"


class _DropBelowError(logging.Filter):
    """Pass only ERROR and above."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


def _silence_robosuite() -> None:
    # A filter, not a level: robosuite sets its logger's level itself when it is imported, after this runs.
    logger = logging.getLogger(_ROBOSUITE_LOGGER)
    if not any(isinstance(f, _DropBelowError) for f in logger.filters):
        logger.addFilter(_DropBelowError())


_silence_robosuite()
# robosuite reads MUJOCO_GL when imported; keep the package's headless default even if this module is imported alone.
set_headless_default()

from robosuite.controllers import load_composite_controller_config  # noqa: E402
from robosuite.environments.manipulation.door import Door  # noqa: E402

#: Render-quality presets: ``vis.quality`` fields, read when the render context is created.
#: ``"fast"`` turns MSAA off (the big cost on a software renderer: about 1.45x steps/s, mean pixel change about 1.4/255)
#: and the shadow map off (the Door light casts no shadow, so that leaves pixels unchanged and saves about 60 MB).
RENDER_QUALITIES: dict[str, dict[str, int]] = {
    "default": {},
    "fast": {"offsamples": 0, "shadowsize": 0},
}


class DoorTask(Door):
    """robosuite's Door with a render-quality preset applied before its render context is created.

    :param render_quality: a key of :data:`RENDER_QUALITIES`.
    :param kwargs: passed to ``robosuite.environments.manipulation.door.Door``.
    """

    def __init__(self, render_quality: str = "default", **kwargs) -> None:
        if render_quality not in RENDER_QUALITIES:
            raise ValueError(f"Unknown render_quality {render_quality!r}; expected {', '.join(RENDER_QUALITIES)}.")
        self.render_quality = render_quality
        super().__init__(**kwargs)

    def _initialize_sim(self, xml_string: str | None = None) -> None:
        super()._initialize_sim(xml_string)
        # robosuite creates the MjrContext in _reset_internal, right after this, so the settings take effect there.
        for field, value in RENDER_QUALITIES[self.render_quality].items():
            setattr(self.sim.model.vis.quality, field, value)

    def reseed(self, rng: np.random.Generator) -> None:
        """Make the task draw its door placement and initial joint noise from ``rng``.

        robosuite draws both from ``self.rng``, but the placement sampler keeps its own reference to the generator it
        was built with, so both must be replaced.

        :param rng: the task's generator.
        """
        self.rng = rng
        self.placement_initializer.rng = rng


def make_door_task(robot: str, horizon: int, render_quality: str, seed: int | None = None) -> DoorTask:
    """Build the Door task of CoRe's setting (section 3 of ``robosuite-door.md``).

    Operational-space control of the end-effector pose with delta inputs (``OSC_POSE``, robosuite's default for both
    arms) at 20 Hz, the latched door, shaped reward with scale 1, no object state, no robosuite camera observation (the
    environment renders the frame itself, once per step), and soft resets (``hard_reset=False``): a reset re-places the
    door and re-draws the joint noise without rebuilding the simulation.

    :param robot: robosuite robot name, ``"Panda"`` or ``"Jaco"``.
    :param horizon: steps per episode (the task never ends an episode itself: ``ignore_done=True``).
    :param render_quality: a key of :data:`RENDER_QUALITIES`.
    :param seed: seed of the task's generator until :meth:`DoorTask.reseed` replaces it.
    """
    controller = load_composite_controller_config(controller="BASIC", robot=robot)
    # basic.json also configures torso, head, base, legs and a left arm; a single-arm robot only has "right".
    controller["body_parts"] = {"right": controller["body_parts"]["right"]}
    task = DoorTask(
        render_quality=render_quality,
        robots=robot,
        controller_configs=controller,
        control_freq=20,
        horizon=horizon,
        ignore_done=True,
        reward_shaping=True,
        reward_scale=1.0,
        use_latch=True,
        use_camera_obs=False,
        use_object_obs=False,
        has_renderer=False,
        has_offscreen_renderer=True,
        render_camera=None,
        hard_reset=False,
        renderer="mujoco",
        seed=seed,
    )
    # Frames larger than the offscreen buffer (640x480) need no setup: robosuite's render grows the buffer on demand.
    return task


def raw_model(task: DoorTask) -> mujoco.MjModel:
    """The task's ``mujoco.MjModel`` (robosuite wraps it)."""
    return task.sim.model._model


def raw_data(task: DoorTask) -> mujoco.MjData:
    """The task's ``mujoco.MjData`` (robosuite wraps it)."""
    return task.sim.data._data
