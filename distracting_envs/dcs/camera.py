"""Camera distraction: the camera moves on a sphere around its target, as in the Distracting Control Suite.

Mechanics (``dcs-reference.md`` section 2.6). At reset the camera's position relative to its target is turned into
spherical coordinates (radius, horizontal angle, polar angle from +z); each coordinate and the roll get a range around
the start value, and a random pose in the ranges is drawn. At every reset and control step the pose takes a step of a
random walk in Cartesian space: a Gaussian velocity change, clipped to a maximum speed, then the new position is put
back into the ranges and the velocity becomes the displacement actually made (so hitting a bound removes that
component). Static settings have zero velocities, so the camera keeps one pose (relative to the tracked body) for the
whole episode. The pose is written to ``data.cam_xpos``/``cam_xmat`` after the physics step, before rendering.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from distracting_envs.dcs.difficulty import CameraSettings
from distracting_envs.dcs.wrapper import Distraction

# Scalar math uses the `math` module: these run at every physics step, where NumPy's per-call overhead on
# 3-vectors would dominate the camera's cost.


def spherical_to_cartesian(r: float, theta_h: float, theta_v: float) -> np.ndarray:
    """Cartesian point of radius ``r``, azimuth ``theta_h`` and polar angle ``theta_v`` (from +z)."""
    sin_v = math.sin(theta_v)
    return np.array([r * sin_v * math.cos(theta_h), r * sin_v * math.sin(theta_h), r * math.cos(theta_v)])


def cartesian_to_spherical(p: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`spherical_to_cartesian`: ``(r, theta_h, theta_v)``."""
    x, y, z = float(p[0]), float(p[1]), float(p[2])
    horizontal = math.hypot(x, y)
    return math.sqrt(horizontal * horizontal + z * z), math.atan2(y, x), math.atan2(horizontal, z)


def _clip(value: float, bounds: tuple[float, float]) -> float:
    return min(max(float(value), bounds[0]), bounds[1])


def _rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_rotation(direction: np.ndarray, upper_quadrant: bool) -> np.ndarray:
    """Camera orientation (columns: camera x, y, z in world frame) whose -z axis points along ``direction``.

    Upper-quadrant domains use yaw/pitch angles, which keep the image's up vector in the vertical plane (the suite
    notes this is unstable near the poles); reacher, whose camera looks straight down, rotates -z onto the direction
    about their common normal instead.
    """
    d = direction / math.sqrt(float(direction @ direction))
    if upper_quadrant:
        yaw = math.atan2(d[0], d[1])
        pitch = math.atan2(d[2], math.hypot(d[0], d[1])) + math.pi / 2
        return _rotation_z(-yaw) @ _rotation_x(pitch)
    a = np.array([0.0, 0.0, -1.0])
    axis = np.cross(a, d)
    sin_angle, cos_angle = np.linalg.norm(axis), float(np.dot(a, d))
    if sin_angle < 1e-12:
        return np.eye(3) if cos_angle > 0 else _rotation_x(np.pi)
    k = axis / sin_angle
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin_angle * skew + (1 - cos_angle) * skew @ skew


class CameraDistraction(Distraction):
    """Random camera pose on a sphere around the target, with a random-walk velocity when dynamic.

    :param settings: ranges and random-walk sizes (see :func:`distracting_envs.dcs.difficulty.camera_settings`).
    :param camera_id: the camera that is moved (the one rendered).
    :param limit_to_upper_quadrant: keep the camera above the horizon and on the -y half (all domains but reacher).
    """

    name = "camera"

    def __init__(self, settings: CameraSettings, camera_id: int = 0, limit_to_upper_quadrant: bool = True) -> None:
        super().__init__()
        self.settings = settings
        self.camera_id = camera_id
        self.limit_to_upper_quadrant = limit_to_upper_quadrant
        self.pose = np.zeros(4)  # r, theta_h, theta_v, roll

    def reset(self, physics: Any) -> None:
        model, data, cam = physics.model, physics.data, self.camera_id
        mode = model.cam_mode[cam]
        if mode not in (mujoco.mjtCamLight.mjCAMLIGHT_FIXED, mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM):
            raise ValueError(
                f"The camera distraction supports fixed and trackcom cameras; camera {cam} has mode {mode}."
            )
        self._track_com = mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
        position = data.cam_xpos[cam].copy()
        com = data.subtree_com[1].copy()
        forward = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
        self._target = position + forward * np.linalg.norm(com - position)
        start = position - com if self._track_com else position
        r, theta_h, theta_v = cartesian_to_spherical(start)
        s = self.settings
        h_range = (theta_h - s.horizontal_delta, theta_h + s.horizontal_delta)
        v_range = (theta_v - s.vertical_delta, theta_v + s.vertical_delta)
        if self.limit_to_upper_quadrant:
            v_range = (max(v_range[0], 0.0), min(v_range[1], np.pi / 2))
            h_range = (max(h_range[0], -np.pi), min(h_range[1], 0.0))
        self.ranges: dict[str, tuple[float, float]] = {
            "r": (max(r * (1 - s.max_zoom_in_percent), 0.0), r * (1 + s.max_zoom_out_percent)),
            "theta_h": h_range,
            "theta_v": v_range,
            "roll": (-s.roll_delta, s.roll_delta),
        }
        self._vel_scaling = r / 4.0
        rnd = self.random
        self.pose = np.array([rnd.uniform(*self.ranges[k]) for k in ("r", "theta_h", "theta_v", "roll")])
        direction = rnd.randn(3)
        self.velocity = direction / np.linalg.norm(direction) * rnd.uniform(0.0, s.max_vel)
        self.roll_velocity = rnd.uniform(-s.max_roll_vel, s.max_roll_vel)
        self._apply(physics)

    def step(self, physics: Any) -> None:
        self._apply(physics)

    def _apply(self, physics: Any) -> None:
        s, rnd = self.settings, self.random
        # Random-walk the velocities (zero std when static), then cap the speed.
        self.velocity = self.velocity + rnd.randn(3) * s.vel_std * self._vel_scaling
        self.roll_velocity = self.roll_velocity + rnd.randn() * s.roll_std
        max_speed = s.max_vel * self._vel_scaling
        speed = math.sqrt(float(self.velocity @ self.velocity))
        if speed > max_speed:
            self.velocity = self.velocity * (max_speed / speed) if max_speed > 0 else np.zeros(3)
        self.roll_velocity = _clip(self.roll_velocity, (-s.max_roll_vel, s.max_roll_vel))
        # Move, put the position back into the ranges, and keep only the displacement actually made.
        old = spherical_to_cartesian(*self.pose[:3])
        r, theta_h, theta_v = cartesian_to_spherical(old + self.velocity)
        r = _clip(r, self.ranges["r"])
        theta_h = _clip(theta_h, self.ranges["theta_h"])
        theta_v = _clip(theta_v, self.ranges["theta_v"])
        new = spherical_to_cartesian(r, theta_h, theta_v)
        self.velocity = new - old
        roll = _clip(self.pose[3] + self.roll_velocity, self.ranges["roll"])
        self.roll_velocity = roll - self.pose[3]
        self.pose = np.array([r, theta_h, theta_v, roll])
        self._write(physics, new)

    def _write(self, physics: Any, relative_position: np.ndarray) -> None:
        data, cam = physics.data, self.camera_id
        if self._track_com:
            # MuJoCo has just re-placed the tracking camera next to the moved body: aim at its current target.
            com = data.subtree_com[1]
            position = data.cam_xpos[cam]
            forward = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
            offset = com - position
            target = position + forward * math.sqrt(float(offset @ offset))
            world_position = relative_position + com
        else:
            target = self._target
            world_position = relative_position
        rotation = look_at_rotation(target - world_position, self.limit_to_upper_quadrant) @ _rotation_z(self.pose[3])
        data.cam_xpos[cam] = world_position
        data.cam_xmat[cam] = rotation.reshape(-1)

    def state(self) -> dict[str, Any]:
        return {"camera_pose": self.pose.astype(np.float32)}
