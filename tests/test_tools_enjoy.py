"""``python -m sb3_core.zoo.enjoy`` on the registered IDs: a window of a watchable size under Xvfb, and one error line
for a log folder that holds no run or no model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import distracting_envs  # noqa: F401  (registers the IDs)
from sb3_core.zoo import enjoy
from test_envs_human import xvfb

#: Each ID with the small render it is shown at: a 64x64 frame, as the CPU configs render, is shown 8x.
REAL_IDS = {
    "DCS/cartpole-swingup-dynamic-medium-v0": {
        "height": 64,
        "width": 64,
        "render_height": 64,
        "render_width": 64,
        "render_quality": "fast",
    },
    "Robosuite/door-panda-clean-pixels-v0": {"render_size": 64, "render_quality": "fast", "horizon": 5},
}
WINDOW_SIDE = 64 * 8

# One child for both IDs (torch and rl_zoo3 take seconds to import). For each: an untrained SAC on the real env,
# saved in rl_zoo3's layout with the env kwargs in args.yml, then `enjoy` on it. enjoy closes the env, and so the
# window, when it ends: the screenshot (of the whole X screen, not of pygame's surface) is taken just before the
# window goes, while it still shows the last frame. SDL draws its software framebuffer with an XSync, so the X server
# has that frame by then.
CHILD = """
import json, os, sys, traceback
from pathlib import Path

import gymnasium as gym
import pygame
import yaml
from PIL import ImageGrab
from stable_baselines3 import SAC

import distracting_envs
from sb3_core.zoo import enjoy

out, ids = Path(sys.argv[1]), json.loads(sys.argv[2])
shot = None
quit_display = pygame.display.quit


def screenshot_then_quit():
    if pygame.display.get_init() and pygame.display.get_surface() is not None:
        ImageGrab.grab(xdisplay=os.environ["DISPLAY"]).save(shot)
    quit_display()


pygame.display.quit = screenshot_then_quit
failed = False
for env_id, env_kwargs in ids.items():
    name = env_id.replace("/", "-")
    run = out / "logs" / "sac" / f"{name}_1"
    (run / name).mkdir(parents=True)
    env = gym.make(env_id, **env_kwargs)
    model = SAC("MlpPolicy", env, buffer_size=1, policy_kwargs={"net_arch": [8]}, device="cpu", seed=0)
    model.save(run / f"{name}.zip")
    env.close()
    (run / name / "args.yml").write_text(yaml.safe_dump({"env_kwargs": env_kwargs}))
    shot = out / f"{name}.png"
    try:
        enjoy.main(["--algo", "sac", "--env", env_id, "-f", str(out / "logs"), "--exp-id", "1", "-n", "4"])
    except BaseException:
        traceback.print_exc()
        failed = True
sys.exit(1 if failed else 0)
"""


@pytest.fixture(scope="module")
def enjoy_screenshots(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """Run enjoy on each of :data:`REAL_IDS` on a fresh Xvfb screen; the screenshots' folder and the child's result."""
    out = tmp_path_factory.mktemp("enjoy")
    environ = {**os.environ, "SDL_VIDEO_WINDOW_POS": "0,0", "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    with xvfb("800x600x24", "-br") as display:  # -br: a black root, so only the window has pixels
        result = subprocess.run(
            [sys.executable, "-c", CHILD, str(out), json.dumps(REAL_IDS)],
            env={**environ, "DISPLAY": display},
            capture_output=True,
            text=True,
            timeout=300,
        )
    return out, result


@pytest.mark.parametrize("env_id", list(REAL_IDS))
def test_enjoy_shows_a_real_id_in_a_watchable_window(enjoy_screenshots, env_id):
    out, result = enjoy_screenshots
    shot = out / f"{env_id.replace('/', '-')}.png"
    assert shot.is_file(), result.stderr[-3000:]
    assert "cannot be shown" not in result.stderr and result.returncode == 0, result.stderr[-3000:]
    screen = np.asarray(Image.open(shot).convert("RGB"))
    rows, cols = np.nonzero(screen.any(axis=2))
    window = screen[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1]
    assert window.shape == (WINDOW_SIDE, WINDOW_SIDE, 3), f"the window is {window.shape[1]}x{window.shape[0]} px"
    assert (window.max(axis=2) > 0).mean() > 0.5 and len(np.unique(window.reshape(-1, 3), axis=0)) > 20
    # Each frame pixel is an 8x8 block: the window shows the agent's frame, enlarged, not a resampled one.
    assert np.array_equal(window, np.repeat(np.repeat(window[::8, ::8], 8, axis=0), 8, axis=1))


def test_every_registered_id_passes_the_window_check(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")  # the display check is not what this is about
    for env_id in distracting_envs.list_ids():
        enjoy.check_can_render(env_id)  # exits with an error line otherwise


def _error_line(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        enjoy.main(argv)
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sb3_core.zoo.enjoy: error: "), lines
    return lines[0]


ID = "DCS/cartpole-swingup-clean-v0"


def test_enjoy_on_a_folder_without_runs_says_what_it_expects(tmp_path, capsys):
    empty = tmp_path / "EMPTY"
    line = _error_line(capsys, ["--algo", "coresac", "--env", ID, "-f", str(empty), "--no-render"])
    assert f"no run of coresac on {ID} in {empty / 'coresac'} (the folder does not exist)" in line
    assert f"{empty / 'coresac'}/DCS-cartpole-swingup-clean-v0_N/DCS-cartpole-swingup-clean-v0.zip" in line
    assert f"`python -m sb3_core.zoo.train --algo coresac --env {ID} -f {empty}`" in line


def test_enjoy_names_the_runs_there_and_the_missing_model(tmp_path, capsys):
    logs = tmp_path / "logs"
    (logs / "coresac" / "DCS-cheetah-run-clean-v0_2").mkdir(parents=True)
    line = _error_line(capsys, ["--algo", "coresac", "--env", ID, "-f", str(logs), "--no-render"])
    assert "(runs there: DCS-cheetah-run-clean-v0_2)" in line
    run = logs / "coresac" / "DCS-cartpole-swingup-clean-v0_3"
    run.mkdir()
    (run / "rl_model_500_steps.zip").write_bytes(b"")
    line = _error_line(capsys, ["--algo", "coresac", "--env", ID, "-f", str(logs), "--no-render", "--exp-id", "4"])
    assert "no run DCS-cartpole-swingup-clean-v0_4 in" in line and "DCS-cartpole-swingup-clean-v0_3" in line
    line = _error_line(capsys, ["--algo", "coresac", "--env", ID, "-f", str(logs), "--no-render"])
    assert f"no model {run / 'DCS-cartpole-swingup-clean-v0.zip'} (models there: rl_model_500_steps.zip)" in line
    assert "--load-last-checkpoint" in line
