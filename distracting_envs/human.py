"""``render_mode="human"`` for every ID: Gymnasium's ``HumanRendering`` window over the env's ``rgb_array`` frames.

The environments render offscreen through EGL (see :mod:`distracting_envs._headless`) even when a display is present;
the window is pygame's, which shows each frame after ``reset`` and ``step``. Two things make them coexist:

* pygame is checked for, and a display, before the (slow to build) simulation exists, with errors that say what to do;
* SDL is told not to probe for an accelerated framebuffer. That probe creates a GL context (GLX on X11) in the process
  whose MuJoCo renders through EGL, and with Mesa the next EGL ``MakeCurrent`` then fails with ``BadAccess
  (X_GLXMakeCurrent)``. A window that shows a plain image needs only SDL's software framebuffer.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import gymnasium as gym

#: The install line that brings pygame.
HUMAN_EXTRA_INSTALL = 'pip install "distracting-envs-core[human]"'


def check_human_rendering() -> None:
    """Raise a clear error if a ``render_mode="human"`` window cannot open here; prepare SDL otherwise.

    :raises gymnasium.error.DependencyNotInstalled: pygame is not installed (names the ``human`` extra).
    :raises RuntimeError: no display (``DISPLAY`` unset): suggests ``rgb_array`` or a virtual display (Xvfb).
    """
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame  # noqa: F401
    except ImportError:
        raise gym.error.DependencyNotInstalled(
            f'render_mode="human" opens a pygame window, and pygame is not installed: {HUMAN_EXTRA_INSTALL}'
        ) from None
    if not os.environ.get("DISPLAY"):
        raise RuntimeError(
            'render_mode="human" opens a window, but there is no display (DISPLAY is not set). Use '
            'render_mode="rgb_array" and save the frames (e.g. `python -m distracting_envs preview ID --out x.gif`), '
            "or start a virtual display first: `Xvfb :99 & export DISPLAY=:99`."
        )
    os.environ.setdefault("SDL_FRAMEBUFFER_ACCELERATION", "0")


def check_render_mode(render_mode: str | None, render_modes: list[str]) -> None:
    """Raise a clear error for a render mode an env class does not take itself.

    :param render_mode: the requested mode.
    :param render_modes: the class's own modes (``metadata["render_modes"]``).
    :raises ValueError: naming the accepted modes, and where ``"human"`` comes from.
    """
    if render_mode is None or render_mode in render_modes:
        return
    where = (
        ' ("human" is added by gym.make(ID, render_mode="human") and the make_* functions, which wrap the env in '
        "a HumanRendering window)"
        if render_mode == "human"
        else ""
    )
    raise ValueError(f"Unknown render_mode {render_mode!r}; this class takes None or {render_modes}{where}.")


def make_with_human_rendering(
    env_cls: Callable[..., gym.Env], *args: Any, render_mode: str | None = None, **kwargs: Any
) -> gym.Env:
    """Build ``env_cls(*args, render_mode=..., **kwargs)``; for ``"human"``, a ``HumanRendering`` over ``rgb_array``.

    :param env_cls: the environment class (it renders ``rgb_array`` frames).
    :param args: positional constructor arguments.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param kwargs: keyword constructor arguments.
    :return: the environment, wrapped in ``gymnasium.wrappers.HumanRendering`` when ``render_mode="human"``.
    """
    if render_mode != "human":
        return env_cls(*args, render_mode=render_mode, **kwargs)
    check_human_rendering()
    return gym.wrappers.HumanRendering(env_cls(*args, render_mode="rgb_array", **kwargs))
