"""``render_mode="human"`` for every ID: Gymnasium's ``HumanRendering`` window over the env's ``rgb_array`` frames.

The environments render offscreen through EGL (see :mod:`distracting_envs._headless`) even when a display is present;
the window is pygame's, which shows each frame after ``reset`` and ``step``. The frames are what the agent sees, often
64x64 px (the CPU configs), too small to watch: :class:`ScaledHumanRendering` enlarges each by a whole factor, pixel
for pixel, until its shorter side is at least :data:`MIN_WINDOW_SIDE`. Two things make the window and EGL coexist:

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
import numpy as np

#: The install line that brings pygame.
HUMAN_EXTRA_INSTALL = 'pip install "distracting-envs-core[human]"'
#: Shortest window side (px) a frame is enlarged to, by a whole factor: 64 px frames show at 512, 240x320 at 480x640.
MIN_WINDOW_SIDE = 480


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


def window_scale(frame_shape: tuple[int, ...], min_side: int = MIN_WINDOW_SIDE) -> int:
    """The whole factor that makes a frame's shorter side at least ``min_side`` px (1 for frames that already are)."""
    return max(1, -(-min_side // min(frame_shape[:2])))


class ScaledHumanRendering(gym.wrappers.HumanRendering):
    """Gymnasium's ``HumanRendering`` window, with every frame enlarged by :func:`window_scale`.

    Each pixel becomes a ``scale x scale`` block (no interpolation), so the window shows exactly the rendered frame.

    :param env: an env with ``render_mode="rgb_array"``.
    :param min_side: the shortest window side in px.
    """

    # HumanRendering sets these to None without annotations, so mypy reads them as always None; a subclass can only
    # widen them to Any (here: the window's size, pygame's Surface and Clock once the window is open, else None).
    screen_size: Any
    window: Any
    clock: Any

    def __init__(self, env: gym.Env, min_side: int = MIN_WINDOW_SIDE) -> None:
        super().__init__(env)
        self.min_side = int(min_side)
        #: The enlargement, fixed by the first frame (the window keeps its size).
        self.scale: int | None = None

    def _render_frame(self) -> None:
        import pygame

        frame = self.env.render()
        assert isinstance(frame, np.ndarray), f"Expected env.render() to return a numpy array, got {type(frame)}"
        if self.scale is None:
            self.scale = window_scale(frame.shape, self.min_side)
        enlarged = np.repeat(np.repeat(frame, self.scale, axis=0), self.scale, axis=1)
        # pygame's surfaces are indexed (x, y).
        surface = pygame.surfarray.make_surface(enlarged.transpose(1, 0, 2))
        if self.window is None:
            pygame.display.init()
            self.screen_size = surface.get_size()
            self.window = pygame.display.set_mode(self.screen_size)
        if self.clock is None:
            self.clock = pygame.time.Clock()
        self.window.blit(surface, (0, 0))
        pygame.event.pump()
        self.clock.tick(self.metadata["render_fps"])
        pygame.display.flip()


def make_with_human_rendering(
    env_cls: Callable[..., gym.Env], *args: Any, render_mode: str | None = None, **kwargs: Any
) -> gym.Env:
    """Build ``env_cls(*args, render_mode=..., **kwargs)``; for ``"human"``, a window over its ``rgb_array`` frames.

    :param env_cls: the environment class (it renders ``rgb_array`` frames).
    :param args: positional constructor arguments.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param kwargs: keyword constructor arguments.
    :return: the environment, wrapped in :class:`ScaledHumanRendering` when ``render_mode="human"``.
    """
    check_keywords(env_cls, kwargs)
    if render_mode != "human":
        return env_cls(*args, render_mode=render_mode, **kwargs)
    check_human_rendering()
    return ScaledHumanRendering(env_cls(*args, render_mode="rgb_array", **kwargs))


def check_keywords(env_cls: Callable[..., gym.Env], kwargs: dict[str, Any]) -> None:
    """One ``TypeError`` line for a keyword the class does not take, with the closest one it does (``heigth`` ->
    ``height``): Python's own error names no alternative and comes under Gymnasium's 20-line traceback."""
    import difflib
    import inspect

    parameters = inspect.signature(env_cls).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return
    for key in kwargs:
        if key not in parameters:
            close = difflib.get_close_matches(key, list(parameters), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; it takes {', '.join(parameters)}"
            raise TypeError(f"{env_cls.__name__} got an unexpected keyword argument {key!r}{hint}")


def human_metadata(env_cls: type[gym.Env]) -> dict[str, Any]:
    """The ``metadata`` of a ``make_*`` entry point: the class's, with ``"human"`` (the function adds the window).

    ``gym.make`` and rl_zoo3's ``enjoy`` read the render modes from the entry point before building anything.
    """
    return {**env_cls.metadata, "render_modes": [*env_cls.metadata["render_modes"], "human"]}
