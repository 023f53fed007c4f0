"""Camera distraction: a small random offset of the camera's position, orientation and field of view.

The ranges are robosuite's ``DEFAULT_CAMERA_ARGS``, which CoRe's color-lighting-camera setting used: position uniform
within +-1 cm per axis, a rotation about a random axis by up to 0.087 rad (about 5 degrees), and the vertical field
of view uniform within +-5 degrees.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from distracting_envs.robosuite.distractions import check_non_negative, random_rotation_quat, resolve_ids


class CameraDistraction:
    """Perturb the pose and field of view of some cameras around their defaults.

    Only the ``mjModel`` camera fields change: call ``mj_forward`` afterwards so ``mjData.cam_xpos``/``cam_xmat`` (what
    the renderer reads) follow.

    :param model: the model to edit in place; its current camera values become the defaults.
    :param camera_names: cameras to perturb; ``None`` for all of them.
    :param position_range: half-width (m) of the uniform offset on each axis of ``cam_pos``.
    :param rotation_angle: largest rotation (rad) about a uniformly random axis, applied in the camera frame.
    :param fovy_range: half-width (degrees) of the uniform offset of ``cam_fovy``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera_names: Sequence[str] | None = None,
        position_range: float = 0.01,
        rotation_angle: float = 0.087,
        fovy_range: float = 5.0,
    ) -> None:
        check_non_negative(position_range=position_range, rotation_angle=rotation_angle, fovy_range=fovy_range)
        self.model = model
        self.camera_ids = resolve_ids(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_names, model.ncam)
        self.position_range = float(position_range)
        self.rotation_angle = float(rotation_angle)
        self.fovy_range = float(fovy_range)
        self._default_pos = model.cam_pos[self.camera_ids].copy()
        self._default_quat = model.cam_quat[self.camera_ids].copy()
        self._default_fovy = model.cam_fovy[self.camera_ids].copy()

    @property
    def changed_textures(self) -> tuple[int, ...]:
        return ()

    def state(self) -> dict[str, np.ndarray]:
        """The perturbed cameras' ``cam_pos`` (n, 3), ``cam_quat`` (n, 4, wxyz) and ``cam_fovy`` (n,) in the model.

        These are the pose relative to the camera's parent body, as sampled; the door env's ``camera_pose()`` gives
        the world pose the renderer uses.
        """
        ids = self.camera_ids
        return {
            "camera_pos": self.model.cam_pos[ids].astype(np.float32),
            "camera_quat": self.model.cam_quat[ids].astype(np.float32),
            "camera_fovy": self.model.cam_fovy[ids].astype(np.float32),
        }

    def sample(self, rng: np.random.Generator) -> None:
        """Write a new pose and field of view for every camera, drawn around the defaults.

        :param rng: the generator to draw from.
        """
        quat = np.empty(4)
        for i, cam_id in enumerate(self.camera_ids):
            offset = rng.uniform(-self.position_range, self.position_range, 3)
            self.model.cam_pos[cam_id] = self._default_pos[i] + offset
            # Right-multiplying rotates about an axis of the camera's own frame, so the size of the tilt does not
            # depend on where the camera points.
            mujoco.mju_mulQuat(quat, self._default_quat[i], random_rotation_quat(rng, self.rotation_angle))
            self.model.cam_quat[cam_id] = quat
            self.model.cam_fovy[cam_id] = self._default_fovy[i] + rng.uniform(-self.fovy_range, self.fovy_range)

    def restore(self) -> None:
        """Write the default camera values back."""
        self.model.cam_pos[self.camera_ids] = self._default_pos
        self.model.cam_quat[self.camera_ids] = self._default_quat
        self.model.cam_fovy[self.camera_ids] = self._default_fovy
