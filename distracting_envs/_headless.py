"""Pick a headless OpenGL backend before dm_control or robosuite is imported.

dm_control falls back to GLFW when ``MUJOCO_GL`` is unset, and GLFW fails without a display. EGL works both on
GPU machines (NVIDIA driver) and on CPU-only machines (Mesa's software renderer), so it is the default. A user's
own setting (``glfw``, ``osmesa``, ``egl``) is always respected.
"""

import os


def set_headless_default() -> str:
    """Set ``MUJOCO_GL=egl`` unless the user chose a backend, and return the backend in use."""
    backend = os.environ.setdefault("MUJOCO_GL", "egl")
    if backend == "osmesa":
        # PyOpenGL must agree with MuJoCo on the platform, otherwise contexts fail to bind.
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    elif backend == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    return backend
