"""render_mode="human": Gymnasium's HumanRendering window over the rgb_array frames, enlarged to a watchable size, on a
real Xvfb display.

Each env runs in a child process with DISPLAY set to a fresh Xvfb server, so that the window, SDL and the X connection
never touch the test process; the child checks that the window shows the env's latest frame and that close() is clean.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator

import gymnasium as gym
import pytest

import distracting_envs  # noqa: F401
from conftest import SMALL_RENDER

CHILD = """
import json, sys
import gymnasium as gym, numpy as np, pygame
import distracting_envs

env_id, kwargs = sys.argv[1], json.loads(sys.argv[2])
env = gym.make(env_id, render_mode="human", **kwargs)
assert env.render_mode == "human", env.render_mode
env.reset(seed=0)
for _ in range(3):
    env.step(env.action_space.sample())
shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
frame = env.unwrapped.render()
scale = env.get_wrapper_attr("scale")
assert min(shown.shape[:2]) >= 480, f"the window is {shown.shape[1]}x{shown.shape[0]} px, too small to watch"
enlarged = np.repeat(np.repeat(frame, scale, axis=0), scale, axis=1)
assert shown.shape == enlarged.shape and np.array_equal(shown, enlarged), "the window does not show the latest frame"
env.close()
print("window", shown.shape, "scale", scale)
"""


@contextlib.contextmanager
def xvfb(screen: str = "640x480x24", *options: str) -> Iterator[str]:
    """A fresh Xvfb server on a free display number (Xvfb picks it: -displayfd); yields its DISPLAY name.

    :param screen: the screen's WIDTHxHEIGHTxDEPTH.
    :param options: more Xvfb options (e.g. ``-br``: a black root window, so screenshots show only windows).
    """
    binary = shutil.which("Xvfb")
    if binary is None:
        pytest.fail("Xvfb is not installed; it is part of the test install (apt-get install xvfb).")
    read_end, write_end = os.pipe()
    server = subprocess.Popen(
        [binary, "-displayfd", str(write_end), "-screen", "0", screen, "-nolisten", "tcp", *options],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    # Xvfb writes the number and the newline separately, and dies (EPIPE) if the pipe closes in between: read both.
    received = b""
    deadline = time.monotonic() + 30
    while not received.endswith(b"\n") and select.select([read_end], [], [], max(0.0, deadline - time.monotonic()))[0]:
        chunk = os.read(read_end, 64)
        if not chunk:
            break
        received += chunk
    os.close(read_end)
    number = received.decode().strip()
    if not number:
        server.kill()
        pytest.fail("Xvfb did not report a display number within 30 s.")
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


@pytest.fixture(scope="module")
def xvfb_display() -> Iterator[str]:
    """A virtual display for the module's windows."""
    with xvfb() as display:
        yield display


def _run_human(env_id: str, kwargs: dict, display: str) -> subprocess.CompletedProcess:
    environ = {**os.environ, "DISPLAY": display}
    return subprocess.run(
        [sys.executable, "-c", CHILD, env_id, json.dumps(kwargs)],
        env=environ,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    "env_id, kwargs, shape",
    [
        # A 40x53 render shown 12x, a 64x64 one 8x: the shorter side reaches 480 px.
        ("DCS/cartpole-swingup-dynamic-medium-v0", SMALL_RENDER, "(480, 636, 3) scale 12"),
        (
            "Robosuite/door-panda-clean-pixels-v0",
            {"render_size": 64, "render_quality": "fast"},
            "(512, 512, 3) scale 8",
        ),
    ],
)
def test_human_window_shows_the_frames_and_closes_cleanly(xvfb_display, env_id, kwargs, shape):
    out = _run_human(env_id, kwargs, xvfb_display)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().endswith(f"window {shape}")
    # EGL or X errors at close() are only printed ("Exception ignored ..."), so read stderr too.
    for sign in ("Traceback", "Exception ignored", "EGLError", "X Error", "BadAccess"):
        assert sign not in out.stderr, out.stderr[-3000:]


def test_human_without_a_display_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match=r"no display \(DISPLAY is not set\).*rgb_array.*Xvfb"):
        gym.make("DCS/cartpole-swingup-clean-v0", render_mode="human")


def test_human_without_pygame_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # what `import pygame` sees when it is not installed
    for env_id in ("DCS/cartpole-swingup-clean-v0", "Robosuite/door-jaco-clean-v0"):
        with pytest.raises(gym.error.DependencyNotInstalled, match=r'pip install "distracting-envs-core\[human\]"'):
            gym.make(env_id, render_mode="human")


def test_env_classes_point_to_the_make_path_for_human():
    from distracting_envs.dcs.env import DistractingControlEnv

    with pytest.raises(ValueError, match=r"takes None or \['rgb_array'\].*HumanRendering"):
        DistractingControlEnv("cartpole", "swingup", render_mode="human")
