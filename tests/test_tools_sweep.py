"""``sb3_core.zoo.sweep`` on a real local Ray cluster with two CPUs: a killed worker is retried and resumes, finished
cells are skipped, an interrupted cell resumes from its checkpoint, and the results files hold every evaluation.

The cells train SB3's SAC on the tiny toy pixel env (``tests/test_zoo_toy_env.py``), 600 steps with a checkpoint and
an evaluation every 200, 5 ms per step so a run can be killed between two checkpoints.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_core.zoo.runs import saved_step
from sb3_core.zoo.sweep import ATTEMPTS_FILE
from test_zoo_toy_env import TOY_ID

TESTS = Path(__file__).parent
STEPS, SAVE_EVERY, EPISODE = 600, 200, 20
TOY_NAME = TOY_ID.replace("/", "-")
TRAIN_ARGS = ["--gym-packages", "test_zoo_toy_env", "--eval-episodes", "1"]
ENTRY = {
    "policy": "MlpPolicy",
    "n_timesteps": STEPS,
    "buffer_size": 2000,
    "learning_starts": 100,
    "batch_size": 16,
    "train_freq": 4,
    "policy_kwargs": "dict(net_arch=[16])",
    # 5 ms per step: slow enough to kill between two checkpoints, whatever the machine's load.
    "env_kwargs": {"height": 8, "width": 8, "episode_length": EPISODE, "step_sleep": 0.005},
    "save_freq": SAVE_EVERY,
    "eval_freq": SAVE_EVERY,
}


def _environ() -> dict[str, str]:
    # The Ray workers inherit it from the local cluster the sweep starts, so they import the toy env too.
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}


def _write_conf(folder: Path) -> Path:
    conf = folder / "conf.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: ENTRY}))
    return conf


def _sweep_command(folder: Path, *options: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_core.zoo.sweep",
        "-f",
        str(folder),
        "--num-cpus",
        "2",
        *options,
        "--",
        *TRAIN_ARGS,
    ]


def _episodes_logged(monitor: Path) -> int:
    return max(len(monitor.read_text().splitlines()) - 2, 0) if monitor.is_file() else 0


def _wait_past_step_440(run: Path, process: subprocess.Popen, what: str) -> None:
    """Wait until the run is past its 400-step checkpoint (22 episodes = 440 steps), before it ends (600)."""
    deadline = time.monotonic() + 240
    while _episodes_logged(run / "0.monitor.csv") < 22:
        if process.poll() is not None:
            raise AssertionError(f"{what} ended early:\n{process.communicate()[0][-3000:]}")
        assert time.monotonic() < deadline, f"{what} did not reach step 440 in time"
        time.sleep(0.05)


def _attempts(cell_folder: Path) -> list[dict]:
    return [json.loads(line) for line in (cell_folder / ATTEMPTS_FILE).read_text().splitlines()]


def _results(folder: Path) -> list[dict[str, str]]:
    with open(folder / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def killed_sweep(tmp_path_factory):
    """A two-cell sweep (variants ``sac`` and ``sac-tau``) during which ``sac-tau``'s worker is SIGKILLed."""
    tmp = tmp_path_factory.mktemp("sweep")
    conf = _write_conf(tmp)
    grid = tmp / "grid.yml"
    grid.write_text(
        yaml.safe_dump(
            {
                "envs": [TOY_ID],
                "seeds": [0],
                "variants": {
                    "sac": {"algo": "sac", "conf": str(conf)},
                    "sac-tau": {"algo": "sac", "conf": str(conf), "params": {"tau": 0.01}},
                },
            }
        )
    )
    folder = tmp / "out"
    command = _sweep_command(folder, "--grid", str(grid))
    killed_cell = folder / "sac-tau" / TOY_NAME / "seed0"
    first_run = killed_cell / "sac" / f"{TOY_NAME}_1"
    process = subprocess.Popen(command, env=_environ(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _wait_past_step_440(first_run, process, "the sweep")
        worker = _attempts(killed_cell)[0]["pid"]
        os.kill(worker, signal.SIGKILL)
        # A copy of the interrupted cell, for the sweep-restart test (Ray's retry writes a new run folder only).
        shutil.copytree(killed_cell, tmp / "interrupted_cell")
        killed_at = {
            "final_model": (first_run / f"{TOY_NAME}.zip").exists(),
            "checkpoint_400": (first_run / "rl_model_400_steps.zip").is_file(),
            "checkpoint_600": (first_run / "rl_model_600_steps.zip").exists(),
        }
        output, _ = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
    return {
        "folder": folder,
        "command": command,
        "output": output,
        "returncode": process.returncode,
        "killed_cell": killed_cell,
        "worker": worker,
        "killed_at": killed_at,
        "grid": grid,
        "interrupted_cell": tmp / "interrupted_cell",
    }


def test_killed_worker_is_retried_by_ray_and_resumes_from_its_checkpoint(killed_sweep):
    assert killed_sweep["returncode"] == 0, killed_sweep["output"][-4000:]
    killed_at = killed_sweep["killed_at"]
    assert killed_at["checkpoint_400"] and not killed_at["checkpoint_600"], "not killed between two checkpoints"
    assert not killed_at["final_model"], "killed too late: the cell had finished"

    cell = killed_sweep["killed_cell"]
    retry = [a for a in _attempts(cell) if "start" in a][1]
    assert retry["pid"] != killed_sweep["worker"], "the retry runs in a new worker process"
    assert retry["resume_step"] == 400 and retry["resume_from"].endswith(f"{TOY_NAME}_1")
    resumed = cell / "sac" / f"{TOY_NAME}_2"
    assert saved_step(resumed / f"{TOY_NAME}.zip") == STEPS
    # At most the steps since the checkpoint were lost: the retry trained 400 -> 600 and continued the curve.
    assert list(np.load(resumed / "evaluations.npz")["timesteps"]) == [200, 400, 600]
    with open(resumed / TOY_NAME / "config.yml") as f:
        assert yaml.load(f, Loader=yaml.UnsafeLoader)["tau"] == 0.01  # the variant's hyperparameter, kept on resume

    other = killed_sweep["folder"] / "sac" / TOY_NAME / "seed0" / "sac" / f"{TOY_NAME}_1"
    assert saved_step(other / f"{TOY_NAME}.zip") == STEPS, "the other cell ran to its end"
    assert not (other.parent / f"{TOY_NAME}_2").exists()


def test_results_files_hold_every_evaluation_of_every_cell(killed_sweep):
    folder = killed_sweep["folder"]
    rows = _results(folder)
    assert [(r["variant"], int(r["env_steps"])) for r in rows] == [
        (variant, step) for variant in ("sac", "sac-tau") for step in (200, 400, 600)
    ]
    assert {r["algo"] for r in rows} == {"sac"} and {r["finished"] for r in rows} == {"True"}
    assert all(r["n_episodes"] == "1" and r["env"] == TOY_ID for r in rows)
    # The killed cell's rows come from its resumed run folder, whose evaluations.npz has the whole curve.
    # (run_dir is relative to the sweep folder)
    assert {r["run_dir"] for r in rows if r["variant"] == "sac-tau"} == {
        (killed_sweep["killed_cell"] / "sac" / f"{TOY_NAME}_2").relative_to(folder).as_posix()
    }
    summary = (folder / "summary.md").read_text()
    last = {r["variant"]: float(r["mean_return"]) for r in rows if r["env_steps"] == "600"}
    assert f"| sac-tau | sac | `{TOY_ID}` | {last['sac-tau']:.1f} (1 seed) |" in summary


def test_finished_cells_are_skipped(killed_sweep):
    folder = killed_sweep["folder"]
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*.zip")}
    attempts_before = {p: p.read_text() for p in folder.rglob(ATTEMPTS_FILE)}
    again = subprocess.run(killed_sweep["command"], env=_environ(), capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stdout.count("skipped") == 2, again.stdout
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*.zip")} == before, "a finished cell was trained again"
    assert {p: p.read_text() for p in folder.rglob(ATTEMPTS_FILE)} == attempts_before
    assert len(_results(folder)) == 6


def test_finished_cells_get_only_their_final_evaluation_when_it_is_asked_for(killed_sweep, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(killed_sweep["folder"], folder)
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*.zip")}
    command = _sweep_command(folder, "--grid", str(killed_sweep["grid"]), "--final-episodes", "1")
    done = subprocess.run(command, env=_environ(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    for variant in ("sac", "sac-tau"):
        assert f"{variant} {TOY_ID} seed 0: submitted, finished at step {STEPS}, for its final evaluation only" in (
            done.stdout
        )
    assert done.stdout.count(f"evaluated at {STEPS} steps") == 2, done.stdout
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*.zip")} == before, "a finished cell was trained again"
    with open(folder / "final.csv", newline="") as f:
        assert sorted(row["variant"] for row in csv.DictReader(f)) == ["sac", "sac-tau"]


def test_interrupted_cell_resumes_from_its_newest_checkpoint_and_new_cells_start(killed_sweep, tmp_path):
    # A new sweep whose seed 0 is the cell interrupted by SIGKILL between its 400 and 600 checkpoints.
    folder = tmp_path / "out"
    cell = folder / "sac-tau" / TOY_NAME / "seed0"
    shutil.copytree(killed_sweep["interrupted_cell"], cell)
    first = cell / "sac" / f"{TOY_NAME}_1"
    assert (first / "rl_model_400_steps.zip").is_file() and not (first / f"{TOY_NAME}.zip").exists()

    grid = str(killed_sweep["grid"])
    command = _sweep_command(folder, "--grid", grid, "--variant", "sac-tau", "--seed", "0", "1")
    done = subprocess.run(command, env=_environ(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    assert not (folder / "sac").exists(), "--variant sac-tau ran the sac variant too"
    assert f"sac-tau {TOY_ID} seed 0: submitted, resuming from step 400" in done.stdout
    assert f"sac-tau {TOY_ID} seed 1: submitted, new" in done.stdout
    resumed = cell / "sac" / f"{TOY_NAME}_2"
    assert saved_step(resumed / f"{TOY_NAME}.zip") == STEPS
    assert list(np.load(resumed / "evaluations.npz")["timesteps"]) == [200, 400, 600]
    assert "Resuming at step 400: 200 steps left to 600" in (cell / "train.log").read_text()
    fresh = folder / "sac-tau" / TOY_NAME / "seed1" / "sac" / f"{TOY_NAME}_1"
    assert saved_step(fresh / f"{TOY_NAME}.zip") == STEPS

    # Two seeds of one variant: the summary is their mean ± standard error at the last common step.
    last = [float(r["mean_return"]) for r in _results(folder) if r["env_steps"] == "600"]
    assert len(last) == 2
    stderr = np.std(last, ddof=1) / np.sqrt(2)
    assert f"{np.mean(last):.1f} ± {stderr:.1f} (2 seeds)" in (folder / "summary.md").read_text()


def test_ctrl_c_stops_the_sweep_with_one_line_saying_how_to_finish_the_grid(tmp_path):
    conf = _write_conf(tmp_path)
    grid = tmp_path / "grid.yml"
    grid.write_text(
        yaml.safe_dump({"envs": [TOY_ID], "seeds": [0], "variants": {"sac": {"algo": "sac", "conf": str(conf)}}})
    )
    folder = tmp_path / "out"
    process = subprocess.Popen(
        _sweep_command(folder, "--grid", str(grid)),
        env=_environ(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    monitor = folder / "sac" / TOY_NAME / "seed0" / "sac" / f"{TOY_NAME}_1" / "0.monitor.csv"
    deadline = time.monotonic() + 240
    while _episodes_logged(monitor) < 2:
        assert process.poll() is None and time.monotonic() < deadline, "the sweep did not start its cell"
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err[-3000:]
    assert (
        err.strip()
        .splitlines()[-1]
        .startswith("sb3_core.zoo.sweep: interrupted: the running cells stopped; the same command finishes the grid")
    )
    assert "Traceback" not in err
