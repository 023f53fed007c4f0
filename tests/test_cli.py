"""The `python -m distracting_envs` command line."""

import subprocess
import sys

import cv2
import pytest
from PIL import Image, ImageSequence

from distracting_envs import list_ids
from distracting_envs.__main__ import main


def test_list_prints_every_id(capsys):
    assert main(["list"]) == 0
    assert capsys.readouterr().out.split() == list_ids()


def test_preview_writes_png_strip_and_gif(tmp_path):
    png = tmp_path / "strip.png"
    kwargs = ["height=40", "width=40", 'render_quality="fast"']
    assert (
        main(
            ["preview", "DCS/walker-walk-dynamic-medium-v0", "--out", str(png), "--steps", "6", "--env-kwargs", *kwargs]
        )
        == 0
    )
    image = cv2.imread(str(png))
    assert image.shape == (40, 6 * 40, 3)
    gif = tmp_path / "roll.gif"
    assert (
        main(["preview", "DCS/cartpole-swingup-clean-v0", "--out", str(gif), "--steps", "4", "--env-kwargs", *kwargs])
        == 0
    )
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_preview_gif_plays_at_the_env_frame_rate(tmp_path):
    gif = tmp_path / "roll.gif"
    assert (
        main(
            [
                "preview",
                "DCS/cheetah-run-clean-v0",
                "--out",
                str(gif),
                "--steps",
                "5",
                "--env-kwargs",
                "height=40",
                "width=40",
                'render_quality="fast"',
            ]
        )
        == 0
    )
    with Image.open(gif) as image:
        durations = [frame.info.get("duration") for frame in ImageSequence.Iterator(image)]
    # cheetah: 0.01 s control step x action repeat 4 = 25 frames/s, i.e. 40 ms per frame (GIF delays are in 1/100 s).
    assert durations == [40] * 5


def test_preview_rejects_bad_input(tmp_path, capsys):
    assert main(["preview", "DCS/cheetah-run-sideways-v0", "--out", str(tmp_path / "x.gif")]) == 2
    assert "unknown environment ID" in capsys.readouterr().err
    assert main(["preview", "DCS/cheetah-run-clean-v0", "--out", str(tmp_path / "x.mp3")]) == 2
    assert ".gif or .png" in capsys.readouterr().err


def test_check_davis_exit_codes(davis_folder, tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "distracting_envs", "check-davis", davis_folder], capture_output=True, text=True
    )
    assert out.returncode == 1 and "INCOMPLETE" in out.stdout and "missing: classic-car" in out.stdout
    out = subprocess.run(
        [sys.executable, "-m", "distracting_envs", "check-davis", str(tmp_path / "none")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "does not exist" in out.stderr


#: reST markup that argparse would print as is.
REST_MARKUP = ("``", ":func:", ":class:", ":mod:", ":param")


@pytest.mark.parametrize("command", [[], ["list"], ["preview"], ["check-davis"]])
def test_help_is_plain_text(capsys, command):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: python -m distracting_envs")
    assert not [mark for mark in REST_MARKUP if mark in text], text


def test_the_training_tools_unknown_id_error_points_to_the_list_command(capsys):
    from sb3_core.zoo import train

    with pytest.raises(SystemExit) as exit_info:
        train.main(["--algo", "coresac", "--env", "DCS/cartpole-swingup-clen-v0"])
    assert exit_info.value.code == 2
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and "unknown env ID 'DCS/cartpole-swingup-clen-v0'" in line
    assert "`python -m distracting_envs list` prints this project's IDs" in line and "list_ids" not in line
    # The command it names prints the ID it suggests.
    assert main(["list"]) == 0
    assert "DCS/cartpole-swingup-clean-v0" in capsys.readouterr().out.split()


def test_preview_suggests_the_closest_ids_and_names_a_misspelled_kwarg(tmp_path, capsys):
    out = str(tmp_path / "p.png")
    assert main(["preview", "DCS/cheetah-run-dynamic-meduim-v0", "--out", out]) == 2
    assert "Similar: DCS/cheetah-run-dynamic-medium-v0" in capsys.readouterr().err
    assert main(["preview", "DCS/cheetah-run-clean-v0", "--out", out, "--env-kwargs", "heigth=64"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: DistractingControlEnv got an unexpected keyword argument 'heigth'; did you mean 'height'?"]


class _FakeEnv:
    """Stands in for an env in ``preview``: a Box action space and 8x8 frames, built and stepped in no time."""

    metadata = {"render_fps": 25}

    def __init__(self):
        import gymnasium as gym
        import numpy as np

        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,))
        self.frame = np.zeros((8, 8, 3), dtype=np.uint8)

    def reset(self, seed=None):
        return self.frame, {}

    def step(self, action):
        return self.frame, 0.0, False, False, {}

    def close(self):
        pass


def test_preview_of_a_door_id_says_its_first_step_compiles(tmp_path, capsys, monkeypatch):
    """robosuite compiles its controllers (numba) on the first step, half a minute on a 2-core CPU: the preview
    says so before it, and only for the door."""
    import gymnasium as gym

    monkeypatch.setattr(gym, "make", lambda *args, **kwargs: _FakeEnv())
    assert (
        main(["preview", "Robosuite/door-panda-clean-pixels-v0", "--out", str(tmp_path / "d.png"), "--steps", "3"]) == 0
    )
    err = capsys.readouterr().err
    assert "preview: the first step compiles robosuite's controllers (numba; up to about 30 s on a 2-core CPU" in err
    assert main(["preview", "DCS/cheetah-run-clean-v0", "--out", str(tmp_path / "c.png"), "--steps", "3"]) == 0
    assert "compiles" not in capsys.readouterr().err
