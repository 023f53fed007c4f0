"""Train, stop with Ctrl-C or SIGTERM at any time or kill -9 between checkpoints, resume with the README's command;
failed starts leave no empty folder; ``args.yml``/``config.yml`` record the frequencies the run used."""

from __future__ import annotations

import signal
import subprocess
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from test_zoo_toy_env import TOY_ID
from train_runs import (
    NAME,
    TINY,
    TOY_PACKAGE,
    environ,
    episodes_logged,
    process_argv,
    run_process,
    toy_command,
    train_command,
    write_conf,
)

EPISODE = 20
#: The kill -9 run: its length and its checkpoint (and evaluation) frequency.
STEPS, SAVE_EVERY = 600, 200
#: The optimizers a checkpoint zip holds next to the policy.
OPTIMIZERS = {
    "sac": ["actor.optimizer.pth", "critic.optimizer.pth"],
    "coresac": ["policy.model_optimizer.pth", "policy.critic_optimizer.pth", "policy.actor_optimizer.pth"],
}


def _conf(tmp_path: Path, **extra: object) -> Path:
    entry = {
        **TINY["coresac"],
        "n_timesteps": 2000,
        # 24x24 frames: the toy env's default is 36x36, so a resume that ignored the run's config would fail.
        "env_kwargs": {**TINY["coresac"]["env_kwargs"], "episode_length": EPISODE, "step_sleep": 0.005},
        "save_freq": 1000,  # far beyond where the run is stopped
        "eval_freq": 1000,
        **extra,
    }
    return write_conf(tmp_path, entry)


#: The step count a run stopped after its third episode is logged may save: the monitor writes an episode's line
#: inside that episode's last ``env.step``, and a signal landing before SB3 counts the step loses that one step
#: (the interrupted step's transition is not stored; the resumed run starts a new episode anyway).
FIRST_STEP_AFTER_3_EPISODES = 3 * EPISODE - 1


def _start_and_interrupt(
    command: list[str], monitor: Path, episodes: int, signum: int = signal.SIGINT
) -> subprocess.CompletedProcess:
    """Start a run, press Ctrl-C (SIGINT; or send ``signum``) after ``episodes`` episodes, wait for it to exit."""
    # SIGINT back to its default: a shell without job control starts background jobs with it ignored.
    process = subprocess.Popen(
        command,
        env=environ(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 240
    while episodes_logged(monitor) < episodes:
        if process.poll() is not None:
            raise AssertionError(process.stderr.read()[-3000:])
        assert time.monotonic() < deadline, "the run did not start in time"
        time.sleep(0.05)
    process.send_signal(signum)
    out, err = process.communicate(timeout=120)
    return subprocess.CompletedProcess(command, process.returncode, out, err)


def test_ctrl_c_before_the_first_checkpoint_leaves_a_resumable_run(tmp_path):
    """The README's resume command, `-i RUN_FOLDER` without -conf, on a run stopped long before its first checkpoint."""
    conf, logs = _conf(tmp_path), tmp_path / "logs"
    first = logs / "coresac" / f"{NAME}_1"
    stopped = _start_and_interrupt(toy_command("coresac", conf, logs), first / "0.monitor.csv", episodes=3)
    assert stopped.returncode == 128 + signal.SIGINT, stopped.stderr[-3000:]  # a stopped run is no finished one
    checkpoints = sorted(first.glob("rl_model_*_steps.zip"))
    assert len(checkpoints) == 1, list(first.iterdir())
    steps = int(checkpoints[0].name.split("_")[2])
    assert FIRST_STEP_AFTER_3_EPISODES <= steps < 1000
    assert (first / f"rl_model_replay_buffer_{steps}_steps.pkl").is_file()
    assert f"Interrupted at step {steps}" in stopped.stdout and f"-i {first}" in stopped.stdout

    # No -conf: the run's own config.yml (24x24 frames, 2000 steps) is used, not the packaged file.
    command = _resume_command(logs, first)
    # Stop the resumed run too, once it has collected a few episodes of its own.
    second = logs / "coresac" / f"{NAME}_2"
    resumed = _start_and_interrupt(command, second / "0.monitor.csv", episodes=2)
    assert resumed.returncode == 128 + signal.SIGINT, resumed.stderr[-3000:]
    assert f"Resuming at step {steps}: {2000 - steps} steps left to 2000" in resumed.stdout
    assert "Loading replay buffer" in resumed.stdout and "Restored RNG states" in resumed.stdout
    assert str(first / NAME / "config.yml") in resumed.stdout  # where the hyperparameters came from
    # ... and the final model zip of a stopped run resumes the same way.
    again = _resume_command(logs, second / f"{NAME}.zip", "-n", str(steps + 3 * EPISODE + 4 * EPISODE))
    result = run_process(again)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Resuming at step" in result.stdout and "Loading replay buffer" in result.stdout


def test_sigterm_saves_a_resumable_checkpoint_as_ctrl_c_does(tmp_path):
    """Preemption (timeout, docker stop, Slurm, Ray) sends SIGTERM: the run saves and says how to resume."""
    conf, logs = _conf(tmp_path), tmp_path / "logs"
    first = logs / "coresac" / f"{NAME}_1"
    stopped = _start_and_interrupt(toy_command("coresac", conf, logs), first / "0.monitor.csv", 3, signal.SIGTERM)
    assert stopped.returncode == 128 + signal.SIGTERM, stopped.stderr[-3000:]
    checkpoints = sorted(first.glob("rl_model_*_steps.zip"))
    assert len(checkpoints) == 1, list(first.iterdir())
    steps = int(checkpoints[0].name.split("_")[2])
    assert FIRST_STEP_AFTER_3_EPISODES <= steps < 1000
    assert (first / f"rl_model_replay_buffer_{steps}_steps.pkl").is_file()
    assert f"Interrupted at step {steps}" in stopped.stdout and "Resume with: " in stopped.stdout
    resumed = run_process(_resume_command(logs, first, "-n", str(steps + 2 * EPISODE)))
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f"Resuming at step {steps}" in resumed.stdout and "Restored RNG states" in resumed.stdout


def _resume_command(logs: Path, trained_agent: Path, *extra: str) -> list[str]:
    """The README's resume command: the run's folder or model, no -conf."""
    return train_command(process_argv("coresac", logs, "-i", str(trained_agent), "--num-threads", "1", *extra))


@pytest.mark.parametrize("algo", ["sac", "coresac"])
def test_sigkill_between_checkpoints_then_resume_reaches_the_same_step_count(algo, tmp_path):
    if algo == "coresac":
        pytest.importorskip("sb3_core.core_sac")
    entry = {
        **TINY[algo],
        "n_timesteps": STEPS,
        # 5 ms per step: slow enough to kill between two checkpoints, whatever the machine's load.
        "env_kwargs": {**TINY[algo]["env_kwargs"], "episode_length": EPISODE, "step_sleep": 0.005},
        "save_freq": SAVE_EVERY,
        "eval_freq": SAVE_EVERY,
    }
    conf, logs = write_conf(tmp_path, entry), tmp_path / "logs"
    first = logs / algo / f"{NAME}_1"

    command = toy_command(algo, conf, logs)
    process = subprocess.Popen(command, env=environ(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # Kill once the run is past the 400-step checkpoint (22 episodes = 440 steps) and before it ends (600).
    deadline = time.monotonic() + 240
    while episodes_logged(first / "0.monitor.csv") < 22:
        assert process.poll() is None, process.stderr.read().decode()[-3000:]
        assert time.monotonic() < deadline, "the run did not reach step 440 in time"
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL
    assert not (first / f"{NAME}.zip").exists(), "killed too late: the run had finished"
    assert (first / "rl_model_400_steps.zip").is_file() and not (first / "rl_model_600_steps.zip").exists()
    # The checkpoint holds every optimizer next to the policy.
    with zipfile.ZipFile(first / "rl_model_400_steps.zip") as archive:
        assert {"policy.pth", "ent_coef_optimizer.pth", *OPTIMIZERS[algo]} <= set(archive.namelist())

    # Resume from the run folder (its newest complete checkpoint: 400 steps).
    resumed = run_process(toy_command(algo, conf, logs, "-i", str(first)))
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "Resuming at step 400: 200 steps left to 600" in resumed.stdout
    assert "Restored RNG states" in resumed.stdout
    second = logs / algo / f"{NAME}_2"

    from sb3_core.zoo.hyperparams import algorithm_class

    cls = algorithm_class(algo)
    model = cls.load(second / f"{NAME}.zip", device="cpu")
    assert model.num_timesteps == STEPS
    # The replay buffer came back: the finished run's (next to its final model) holds the 400 steps before the kill
    # plus 200 after.
    model.load_replay_buffer(second / "replay_buffer.pkl")
    assert model.replay_buffer.size() >= STEPS - 5
    # evaluations.npz continues the interrupted run's (200, 400) with the resumed run's 600.
    assert list(np.load(second / "evaluations.npz")["timesteps"]) == [200, 400, 600]


def test_args_and_config_record_the_frequencies_the_run_used(tmp_path):
    from sb3_core.zoo import train

    conf = _conf(tmp_path, n_timesteps=60, eval_freq=40, save_freq=50, n_eval_episodes=1)
    logs = tmp_path / "logs"
    argv = ["--algo", "coresac", "--env", TOY_ID, "-conf", str(conf), "-f", str(logs), "--seed", "1"]
    train.main([*argv, "--env-kwargs", "step_sleep:0.0", *TOY_PACKAGE])
    params = logs / "coresac" / f"{NAME}_1" / NAME
    args = yaml.load((params / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert (args["eval_freq"], args["save_freq"], args["eval_episodes"], args["n_timesteps"]) == (40, 50, 1, 60)
    config = dict(yaml.load((params / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert (config["eval_freq"], config["save_freq"], config["n_eval_episodes"], config["n_timesteps"]) == (
        40,
        50,
        1,
        60,
    )


def test_a_failed_start_leaves_no_empty_run_folder(tmp_path):
    from sb3_core.zoo import train

    conf, logs = _conf(tmp_path), tmp_path / "logs"
    argv = ["--algo", "coresac", "--env", TOY_ID, "-conf", str(conf), "-f", str(logs), *TOY_PACKAGE]
    # Fails after rl_zoo3 created the run folder: the policy cannot be built for this observation.
    with pytest.raises(ValueError, match="NoSuchPolicy"):
        train.main([*argv, "-params", "policy:'NoSuchPolicy'"])
    runs = list((logs / "coresac").glob(f"{NAME}_*")) if (logs / "coresac").is_dir() else []
    assert runs == []


def test_a_bad_hyperparameter_leaves_no_empty_log_or_algorithm_folder(tmp_path, capsys):
    """``-params batchsize:32`` fails after the run folder was claimed: the folders that start made (``-f`` and its
    ``coresac/``) go with it; a ``-f`` that was there before stays."""
    from sb3_core.zoo import train

    conf, logs = _conf(tmp_path), tmp_path / "new" / "logs"
    argv = ["--algo", "coresac", "--env", TOY_ID, "-conf", str(conf), *TOY_PACKAGE]
    with pytest.raises(SystemExit):
        train.main([*argv, "-f", str(logs), "-params", "batchsize:32"])
    assert "unknown hyperparameter 'batchsize'" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    with pytest.raises(SystemExit):
        train.main([*argv, "-f", str(mine), "-params", "batchsize:32"])
    assert mine.is_dir() and list(mine.iterdir()) == []


def test_resuming_a_folder_without_any_model_says_so(tmp_path, capsys):
    from sb3_core.zoo import train

    empty = tmp_path / "run"
    empty.mkdir()
    with pytest.raises(SystemExit):
        train.main(["--algo", "coresac", "--env", TOY_ID, "-i", str(empty), *TOY_PACKAGE])
    assert "no checkpoint (rl_model_*_steps.zip) or final model" in capsys.readouterr().err


def test_seeds_launched_together_into_one_folder_each_get_their_own_run(tmp_path):
    """`for s in 0 1 2; do train --seed $s -f logs & done`: three folders, one seed each, no mixed monitor file."""
    conf, logs = write_conf(tmp_path, {**TINY["sac"], "n_timesteps": 60}), tmp_path / "logs"
    commands = [
        train_command(process_argv("sac", logs, "-conf", str(conf), "--seed", str(seed), "--eval-freq", "-1"))
        for seed in range(3)
    ]
    processes = [
        subprocess.Popen(c, env=environ(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in commands
    ]
    results = [p.communicate(timeout=240) for p in processes]
    assert all(p.returncode == 0 for p in processes), [err[-2000:] for _, err in results]
    runs = sorted((logs / "sac").glob(f"{NAME}_*"))
    assert [r.name for r in runs] == [f"{NAME}_{k}" for k in (1, 2, 3)]
    from sb3_core.zoo.safe_files import load_yaml

    assert sorted(load_yaml(run / NAME / "args.yml")["seed"] for run in runs) == [0, 1, 2]
    for run in runs:  # each monitor file: its header and its own episodes only (60 steps / 20 per episode)
        assert len((run / "0.monitor.csv").read_text().splitlines()) == 2 + 3


def test_a_write_that_fails_is_one_line_naming_the_file_and_what_was_kept(tmp_path):
    """A file size limit stands in for a full disk (root passes every permission check): the replay buffer of the
    second checkpoint cannot be written. One line names it, keeps the first checkpoint, says how to resume; no
    partial file is left."""
    import resource

    conf = _conf(tmp_path, save_freq=300, n_timesteps=2000)
    logs = tmp_path / "logs"

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (700_000, resource.RLIM_INFINITY))

    result = run_process(toy_command("coresac", conf, logs), preexec_fn=limit_file_size)
    assert result.returncode == 1, result.stderr[-3000:]
    line = result.stderr.strip().splitlines()[-1]
    run = logs / "coresac" / f"{NAME}_1"
    assert "cannot write" in line and "File too large" in line and "replay_buffer" in line, line
    assert f"kept the last complete checkpoint {run / 'rl_model_300_steps.zip'}" in line and f"-i {run}" in line
    assert not list(run.glob(".*.tmp")) and not (run / f"{NAME}.zip").exists()


def test_a_best_model_write_that_fails_names_it_and_leaves_no_partial_file(tmp_path):
    """The first evaluation's best_model.zip (some 78 KB) passes a 50 KB file size limit (a full disk): the line
    names it (the failed write() names no file), and neither its staged part nor the temporary curve stays."""
    import resource

    conf, logs = _conf(tmp_path, eval_freq=100, n_timesteps=200), tmp_path / "logs"

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (50_000, resource.RLIM_INFINITY))

    result = run_process(toy_command("coresac", conf, logs), preexec_fn=limit_file_size)
    assert result.returncode == 1, result.stderr[-3000:]
    line = result.stderr.strip().splitlines()[-1]
    run = logs / "coresac" / f"{NAME}_1"
    assert f"cannot write {run / 'best_model.zip'}: File too large; kept nothing resumable yet" in line, line
    assert not (run / ".best_model_staging").exists() and not list(run.glob(".evaluations.tmp*"))
