"""Names in a config run no code: ``callback``, ``env_wrapper`` and ``vec_env_wrapper`` (which rl_zoo3 imports and
calls by their dotted path) resolve only to a class of the kind the key expects, from an allowed package.

Each payload names ``subprocess.call`` or ``pydoc.pipepager`` with a ``touch MARKER`` command. The first test shows
that they are live (rl_zoo3's own resolution runs them); the others that every tool refuses them in one line, from
a run folder (``train -i``, ``enjoy``), a ``-conf`` file, ``-params`` and a sweep grid, and the marker never
appears; then that real classes of allowed packages, and of one's own package with ``--gym-packages``, still work.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import enjoy, sweep, train
from sb3_core.zoo.safe_files import load_yaml
from test_zoo_toy_env import TOY_ID
from train_runs import NAME, TINY, exit_line, toy_argv, train_toy, write_conf

ENTRY = {**TINY["sac"], "env_kwargs": {**TINY["sac"]["env_kwargs"], "episode_length": 10}}


class HalfReward(gym.Wrapper):
    """A wrapper of "the user's own package" (this test module, allowed with --gym-packages)."""

    def step(self, action):  # type: ignore[no-untyped-def]
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, 0.5 * reward, terminated, truncated, info


def _payloads(marker: Path) -> dict[str, list]:
    command = f"touch {marker}"
    return {
        "callback": [{"subprocess.call": {"args": command, "shell": True}}],
        "env_wrapper": [{"pydoc.pipepager": {"cmd": command}}],
        "vec_env_wrapper": [{"pydoc.pipepager": {"cmd": command}}],
    }


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory) -> Path:
    """A finished tiny SAC run with its resumable final state."""
    root = tmp_path_factory.mktemp("named")
    return train_toy(root, "sac", {**ENTRY, "n_timesteps": 20}, "--save-freq", "20", "--eval-freq", "-1")


def _with_key(run: Path, tmp_path: Path, key: str, value: object) -> tuple[Path, Path]:
    """A copy of ``run`` whose config.yml also holds ``key: value``; the copy and its config.yml."""
    copy = tmp_path / "logs" / "sac" / run.name
    shutil.copytree(run, copy)
    config = copy / NAME / "config.yml"
    config.write_text(yaml.safe_dump({**load_yaml(config), key: value}))
    return copy, config


def test_the_name_payloads_are_live_under_rl_zoo3(tmp_path, marker):
    from rl_zoo3.utils import get_callback_list, get_wrapper_class

    payloads = _payloads(marker)
    with pytest.raises(Exception):  # noqa: B017  (the call ran; what it returned is no callback)
        get_callback_list({"callback": payloads["callback"]})[0].on_training_end()
    assert marker.exists()
    marker.unlink()
    wrap = get_wrapper_class({"env_wrapper": payloads["env_wrapper"]})
    with pytest.raises(TypeError):  # pipepager started `touch`, then failed to write the env to it
        wrap(gym.make(TOY_ID))
    deadline = time.monotonic() + 10
    while not marker.exists() and time.monotonic() < deadline:  # the shell runs on its own
        time.sleep(0.05)
    assert marker.exists()


@pytest.mark.parametrize(
    "tool, key",
    [
        ("train -i", "callback"),
        ("train -i", "env_wrapper"),
        ("train -i", "vec_env_wrapper"),
        ("enjoy", "env_wrapper"),
        ("enjoy", "vec_env_wrapper"),
    ],
)
def test_a_run_folder_naming_a_function_is_refused_in_one_line(tool, key, sac_run, tmp_path, marker, capsys):
    run, config = _with_key(sac_run, tmp_path, key, _payloads(marker)[key])
    calls = {
        "train -i": lambda: train.main(toy_argv("sac", tmp_path / "more", "-i", str(run), "-n", "40")),
        "enjoy": lambda: enjoy.main(
            ["--algo", "sac", "--env", TOY_ID, "-f", str(run.parent.parent), "--exp-id", "1", "-n", "3", "--no-render"]
        ),
    }
    line = exit_line(capsys, calls[tool])
    assert key in line and str(config) in line and "subprocess.call" in line or "pydoc.pipepager" in line, line
    assert "--gym-packages" in line, line  # how to allow one's own package
    assert not marker.exists()


def test_a_conf_file_naming_a_function_is_refused_in_one_line(tmp_path, marker, capsys):
    conf = write_conf(tmp_path, {**ENTRY, "n_timesteps": 20, **_payloads(marker)})
    line = exit_line(capsys, lambda: train.main(toy_argv("sac", tmp_path / "logs", "-conf", str(conf))))
    assert "callback" in line and str(conf) in line and "subprocess.call" in line, line
    assert (
        not marker.exists()
        and not (tmp_path / "logs" / "sac").exists()
        or not any((tmp_path / "logs" / "sac").iterdir())
    )


def test_params_naming_a_function_or_a_module_import_nothing(tmp_path, marker, capsys):
    conf = write_conf(tmp_path, {**ENTRY, "n_timesteps": 20})
    argv = toy_argv("sac", tmp_path / "logs", "-conf", str(conf), "-params")
    payload = f"callback:[{{'subprocess.call': {{'args': 'touch {marker}', 'shell': True}}}}]"
    line = exit_line(capsys, lambda: train.main([*argv, payload]))
    assert "callback (from -params)" in line and "subprocess.call" in line, line
    assert not marker.exists()
    sys.modules.pop("this", None)
    line = exit_line(capsys, lambda: train.main([*argv, "callback:'this.d'"]))
    assert "this.d" in line and "nothing of it was imported" in line, line
    assert "this" not in sys.modules  # importing it runs it (it prints the Zen of Python)


def test_a_class_of_another_kind_is_not_called(tmp_path, capsys):
    for key, name in (
        ("callback", "stable_baselines3.common.utils.get_device"),
        ("callback", "gymnasium.wrappers.TimeLimit"),
        ("env_wrapper", "stable_baselines3.common.callbacks.CheckpointCallback"),
    ):
        conf = write_conf(tmp_path, {**ENTRY, key: name})
        line = exit_line(capsys, lambda: train.main(toy_argv("sac", tmp_path / "logs", "-conf", str(conf))))
        assert f"{key} ({TOY_ID} in {conf})" in line and "is not a subclass of" in line, line


@pytest.mark.parametrize("where", ["grid", "conf"])
def test_a_sweep_refuses_a_function_in_its_grid_or_conf_before_any_cell_runs(where, tmp_path, marker, capsys):
    payload = _payloads(marker)["callback"]
    conf = write_conf(tmp_path, {**ENTRY, **({"callback": payload} if where == "conf" else {})})
    grid = tmp_path / "grid.yml"
    params = {"callback": payload} if where == "grid" else {}
    grid.write_text(
        yaml.safe_dump({"envs": [TOY_ID], "variants": {"sac": {"algo": "sac", "conf": str(conf), "params": params}}})
    )
    with pytest.raises(SystemExit):
        sweep.run(["-f", str(tmp_path / "s"), "--grid", str(grid), "--dry-run"])
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "callback" in line and "subprocess.call" in line and str(grid if where == "grid" else conf) in line, line
    assert not marker.exists()


def test_classes_of_allowed_packages_and_of_ones_own_still_work(tmp_path, capsys):
    logs = tmp_path / "logs"
    entry = {
        **ENTRY,
        "n_timesteps": 200,
        "callback": [{"stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes": {"max_episodes": 3}}],
        "env_wrapper": [{"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 5}}, f"{__name__}.HalfReward"],
        "vec_env_wrapper": "stable_baselines3.common.vec_env.VecFrameStack",
    }
    conf = write_conf(tmp_path, entry)
    argv = toy_argv("sac", logs, "-conf", str(conf), "--seed", "0", "--eval-freq", "-1", "--save-replay-buffer")
    # Without --gym-packages, the own wrapper is refused, with the flag that allows it.
    line = exit_line(capsys, lambda: train.main(argv))
    assert f"pass --gym-packages {__name__}" in line, line
    with pytest.raises(TypeError, match="n_stack"):  # VecFrameStack needs its n_stack: rl_zoo3 built it
        train.main([*argv, "--gym-packages", __name__])
    entry["vec_env_wrapper"] = [{"stable_baselines3.common.vec_env.VecFrameStack": {"n_stack": 2}}]
    write_conf(tmp_path, entry)
    train.main([*argv, "--gym-packages", __name__])
    run = sorted((logs / "sac").glob(f"{NAME}_*"))[-1]
    from stable_baselines3 import SAC

    model = SAC.load(run / f"{NAME}.zip")
    model.load_replay_buffer(run / "replay_buffer.pkl")
    rewards, timeouts = model.replay_buffer.rewards[:15].ravel(), model.replay_buffer.timeouts[:15].ravel()
    assert model.num_timesteps == 15  # StopTrainingOnMaxEpisodes: 3 episodes of TimeLimit's 5 steps
    assert timeouts[4] == timeouts[9] == 1 and timeouts[:4].sum() == 0
    assert (rewards <= 0.5 + 1e-6).all()  # HalfReward
    assert model.observation_space.shape[0] == 6  # VecFrameStack: two RGB frames
