"""A continuation is the same run: its seed, its step (also from a final model), its evaluation steps, one replay
buffer on disk, a resume command with the user's flags and a progress display at the run's position.

The runs are in-process ``sb3_core.zoo.train.main`` calls on the toy env, with ``learning_starts`` beyond the run
(no updates), so each takes seconds. Ctrl-C is a real ``KeyboardInterrupt`` raised inside ``env.step``, where a
SIGINT usually lands.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from test_zoo_toy_env import ToyPixelEnv, one_torch_thread  # noqa: F401  (fixture)
from train_runs import NAME, TOY_PACKAGE, exit_line, no_update_conf, toy_argv, train_output

STOP_ID = "ZooToy/pixel-target-stop-v0"
STOP_NAME = "ZooToy-pixel-target-stop-v0"


class CtrlCToyEnv(ToyPixelEnv):
    """The toy env, where the ``STOP_AT``-th training step (over all instances, once per test) raises
    ``KeyboardInterrupt``, as Ctrl-C does."""

    STOP_AT: int | None = None
    steps = 0

    def step(self, action):
        if self.split == "train" and CtrlCToyEnv.STOP_AT is not None:
            CtrlCToyEnv.steps += 1
            if CtrlCToyEnv.steps == CtrlCToyEnv.STOP_AT:
                CtrlCToyEnv.STOP_AT = None
                raise KeyboardInterrupt
        return super().step(action)


if STOP_ID not in gym.registry:
    gym.register(STOP_ID, entry_point=f"{__name__}:CtrlCToyEnv")


def _args(run: Path, name: str) -> dict:
    return dict(yaml.load((run / name / "args.yml").read_text(), Loader=yaml.UnsafeLoader))


def test_ctrl_c_then_the_printed_command_continues_the_same_run(tmp_path, capsys):
    conf, logs = no_update_conf(tmp_path, STOP_ID, n_timesteps=100, eval_freq=20, save_freq=40), tmp_path / "logs"
    first, second = logs / "coresac" / f"{STOP_NAME}_1", logs / "coresac" / f"{STOP_NAME}_2"
    CtrlCToyEnv.STOP_AT, CtrlCToyEnv.steps = 50, 0
    argv = toy_argv("coresac", logs, "-conf", str(conf), "--seed", "7", "-P", env_id=STOP_ID)
    out = train_output(capsys, argv, exit_code=130)  # a stopped run is no finished one
    stopped = 49  # the 50th step raised before it counted
    assert f"Interrupted at step {stopped}" in out
    # The printed command keeps the user's flags (-P, --seed, -conf), with -i naming the run.
    line = next(line for line in out.splitlines() if line.startswith("Resume with: "))
    command = shlex.split(line.removeprefix("Resume with: "))
    assert command[:3] == ["python", "-m", "sb3_core.zoo.train"]
    assert "-P" in command and command[command.index("--seed") + 1] == "7" and command[-2:] == ["-i", str(first)]
    assert list(np.load(first / "evaluations.npz")["timesteps"]) == [20, 40]

    resumed = train_output(capsys, command[3:])
    assert f"Resuming at step {stopped}: {100 - stopped} steps left to 100" in resumed
    args = _args(second, STOP_NAME)
    assert args["seed"] == 7 and args["continues_run"] == f"../{STOP_NAME}_1" and args["resume_step"] == stopped
    # Evaluations and checkpoints fall on the uninterrupted run's steps (60, 80, 100; not 69, 89), after the
    # interrupted run's. Episodic collection ends the run with its episode: 49 + 3 x 20 = 109 steps.
    assert list(np.load(second / "evaluations.npz")["timesteps"]) == [20, 40, 60, 80, 100]
    assert (second / "rl_model_80_steps.zip").is_file() and not (second / "rl_model_89_steps.zip").exists()
    # The display shows the run's position (109 of 109 steps, the total grown past 100), not this part's count.
    assert "109/109" in resumed and "60/51" not in resumed and "109/100" not in resumed
    # One resumable state for the whole run: the continuation's; the first part keeps its models only.
    models = ["rl_model_40_steps.zip", f"rl_model_{stopped}_steps.zip"]
    assert sorted(p.name for p in first.glob("rl_model_*.zip")) == models
    assert sorted(p.name for p in second.glob("*.pkl")) == ["replay_buffer.pkl", "rng_state.pkl"]


def test_extending_a_finished_run_keeps_its_seed_step_and_curve(tmp_path, capsys):
    conf = no_update_conf(tmp_path, n_timesteps=60, eval_freq=20, save_freq=40)
    logs = tmp_path / "logs"
    first, second = logs / "coresac" / f"{NAME}_1", logs / "coresac" / f"{NAME}_2"
    argv = toy_argv("coresac", logs)
    out = train_output(capsys, [*argv, "-conf", str(conf), "--seed", "7"])
    assert out.count("Wrapping the env in a VecTransposeImage.") == 1  # the training env's; not the eval env's too
    # A finished run keeps one resumable state, next to its final model (the 40-step checkpoint's buffer is gone).
    assert sorted(p.name for p in first.glob("*.pkl")) == ["replay_buffer.pkl", "rng_state.pkl"]

    # The README's extension: the final model (its name has no step) and a larger total; no --seed, no -conf.
    resumed = train_output(capsys, [*argv, "-i", str(first / f"{NAME}.zip"), "-n", "100"])
    assert "Resuming at step 60: 40 steps left to 100" in resumed
    config = first / NAME / "config.yml"
    assert f"Loading hyperparameters from: {config}\n" in resumed  # the run's config, not a temporary copy
    args = _args(second, NAME)
    assert args["seed"] == 7 and args["continues_run"] == f"../{NAME}_1" and args["resume_step"] == 60
    assert list(np.load(second / "evaluations.npz")["timesteps"]) == [20, 40, 60, 80, 100]

    from sb3_core import CoReSAC

    model = CoReSAC.load(second / f"{NAME}.zip", device="cpu")
    model.load_replay_buffer(second / "replay_buffer.pkl")
    assert model.num_timesteps == 100 and model.replay_buffer.size() == 100  # the first 60 steps came along
    assert not list(first.glob("*.pkl")), "the superseded part still holds a replay buffer"


def _error(capsys, argv: list[str]) -> str:
    """The last line of a ``train`` (in this process) that must fail."""
    from sb3_core.zoo import train

    return exit_line(capsys, lambda: train.main([*argv, *TOY_PACKAGE]))


def test_resuming_a_superseded_or_dead_folder_names_the_folder_to_use(tmp_path, capsys):
    """-i on the first part of a run whose continuation saved a newer state (its buffers are gone), and on a
    continuation killed before its first checkpoint: one line naming the folder that resumes the run."""
    conf = no_update_conf(tmp_path, n_timesteps=60, eval_freq=20, save_freq=40)
    logs = tmp_path / "logs"
    first, second = logs / "coresac" / f"{NAME}_1", logs / "coresac" / f"{NAME}_2"
    argv = toy_argv("coresac", logs)
    train_output(capsys, [*argv, "-conf", str(conf), "--seed", "7"])
    train_output(capsys, [*argv, "-i", str(first / f"{NAME}.zip"), "-n", "100"])  # second: the run's newest state
    assert not (first / "replay_buffer.pkl").exists()
    for old in (first, first / f"{NAME}.zip", first / "rl_model_40_steps.zip"):
        line = _error(capsys, [*argv, "-i", str(old), "-n", "140"])
        assert f"superseded by the continuation {second}" in line and line.endswith(f"-i {second}"), line
    # A continuation that died before its first checkpoint: its own files only (setup, monitor, no model).
    dead = logs / "coresac" / f"{NAME}_3"
    (dead / NAME).mkdir(parents=True)
    (dead / NAME / "args.yml").write_text(yaml.safe_dump({"seed": 7, "continues_run": f"../{NAME}_2"}))
    (dead / "0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.0,20,0.1\n')
    line = _error(capsys, [*argv, "-i", str(dead), "-n", "140"])
    assert f"continuation of {second} stopped before its first checkpoint" in line and line.endswith(f"-i {second}")
    line = _error(capsys, [*argv, "-i", str(first), "-n", "140"])  # the dead folder is not the one to use
    assert line.endswith(f"-i {second}"), line


def test_resuming_a_superseded_folder_says_only_that(tmp_path, capsys):
    """The first part of a stopped and continued run holds a checkpoint zip (its buffers went to the continuation)
    and a final model: ``-i`` on it names the continuation, and says nothing about resuming from the final model."""
    import pytest

    from sb3_core.zoo import train

    conf = no_update_conf(tmp_path, STOP_ID, n_timesteps=100, eval_freq=20, save_freq=40)
    logs = tmp_path / "logs"
    first, second = logs / "coresac" / f"{STOP_NAME}_1", logs / "coresac" / f"{STOP_NAME}_2"
    argv = toy_argv("coresac", logs, env_id=STOP_ID)
    CtrlCToyEnv.STOP_AT, CtrlCToyEnv.steps = 50, 0
    train_output(capsys, [*argv, "-conf", str(conf), "--seed", "7"], 130)  # stopped at 49, after the 40-step checkpoint
    CtrlCToyEnv.STOP_AT, CtrlCToyEnv.steps = 30, 0
    train_output(capsys, [*argv, "-i", str(first)], 130)  # the continuation, stopped too: it holds the run's state
    assert (first / "rl_model_40_steps.zip").is_file() and (first / f"{STOP_NAME}.zip").is_file()
    with pytest.raises(SystemExit):
        train.main([*argv, "-i", str(first), *TOY_PACKAGE])
    captured = capsys.readouterr()
    assert "resuming from the final model" not in captured.out + captured.err
    (line,) = [line for line in captured.err.splitlines() if line.startswith("sb3_core.zoo.train: error:")]
    assert f"superseded by the continuation {second}" in line and line.endswith(f"-i {second}"), line


def test_resuming_a_finished_run_without_more_steps_says_to_pass_n(tmp_path, capsys):
    conf = no_update_conf(tmp_path, n_timesteps=40, eval_freq=20, save_freq=40)
    logs = tmp_path / "logs"
    argv = toy_argv("coresac", logs)
    train_output(capsys, [*argv, "-conf", str(conf)])
    line = _error(capsys, [*argv, "-i", str(logs / "coresac" / f"{NAME}_1")])
    assert "already at its n_timesteps 40" in line and "pass -n" in line
    assert sorted(p.name for p in (logs / "coresac").iterdir()) == [f"{NAME}_1"]  # no new folder left behind
