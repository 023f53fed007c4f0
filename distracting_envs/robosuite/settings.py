"""The Robosuite door settings of the CoRe paper (section 3.4): the one table the 12 ``Robosuite/door-*`` IDs come from."""

from __future__ import annotations

import dataclasses

#: Arm name in an ID -> robosuite robot name.
ROBOTS: dict[str, str] = {"panda": "Panda", "jaco": "Jaco"}


@dataclasses.dataclass(frozen=True)
class DoorSetting:
    """Which static distractions a door setting samples at every reset.

    :param name: the setting's part of the ID.
    :param color_lighting: randomize texture/material colors and the lighting (position, direction, color).
    :param camera: also randomize the camera pose.
    """

    name: str
    color_lighting: bool
    camera: bool


#: The paper's settings: no distraction, (1) color + lighting, (2) color + lighting + camera.
DOOR_SETTINGS: dict[str, DoorSetting] = {
    s.name: s
    for s in (
        DoorSetting("clean", color_lighting=False, camera=False),
        DoorSetting("color-lighting", color_lighting=True, camera=False),
        DoorSetting("color-lighting-camera", color_lighting=True, camera=True),
    )
}

#: Agent steps per episode (20 Hz control, 500 steps; CoRe appendix A).
DOOR_HORIZON = 500
