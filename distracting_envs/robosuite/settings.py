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

#: The camera the observation is rendered from (CoRe: ``camera_names: frontview``).
DOOR_CAMERA = "frontview"

#: Side of the square rendered frame, in pixels (CoRe appendix A: 256x256).
DOOR_RENDER_SIZE = 256

#: The default crop of a 256x256 upright frame, as (top, left, height, width): the 128x128 centre of CoRe's 144x144 crop
#: box (upright rows 40:184, cols 32:176, ``robosuite-door.md`` section 3), i.e. rows 48:176 and cols 40:168. CoRe
#: trained on random 128 crops inside that box; this is the box's centre crop. For other render sizes it is scaled.
DOOR_CROP_BOX = (48, 40, 128, 128)

#: Observation keys of the Dict variant.
IMAGE_KEY = "image"
PROPRIO_KEY = "proprio"

#: robosuite observation keys concatenated, in this order, into the proprioceptive vector.
#: ``"core"`` is robosuite <= 1.4's ``robot0_proprio-state``, which CoRe used (32-D Panda, 40-D Jaco); ``"full"`` is
#: robosuite 1.5's (50-D Panda, 58-D Jaco: it adds joint positions, joint accelerations and the eef-site quaternion).
PROPRIO_KEYS: dict[str, tuple[str, ...]] = {
    "core": (
        "robot0_joint_pos_cos",
        "robot0_joint_pos_sin",
        "robot0_joint_vel",
        "robot0_eef_pos",
        "robot0_eef_quat",
        "robot0_gripper_qpos",
        "robot0_gripper_qvel",
    ),
    "full": (
        "robot0_joint_pos",
        "robot0_joint_pos_cos",
        "robot0_joint_pos_sin",
        "robot0_joint_vel",
        "robot0_joint_acc",
        "robot0_eef_pos",
        "robot0_eef_quat",
        "robot0_eef_quat_site",
        "robot0_gripper_qpos",
        "robot0_gripper_qvel",
    ),
}
