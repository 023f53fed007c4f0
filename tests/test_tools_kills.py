"""A kill -9 at any of 25 moments of a run (inside every file write of a checkpoint, between a checkpoint and the
evaluation at its step, during an evaluation, during the final save, between updates): ``-i`` resumes it, at most
the steps since the newest complete checkpoint are lost, no evaluation is lost or repeated, and ``plot`` shows one
seed and the whole curve. SIGTERM and SIGINT (Ctrl-C) at the same moments, and in the middle of an evaluation, stop
the run with a resumable state at the step reached (exit status 143, 130), and the resumed curve has every
evaluation once: one cut short by the signal is redone.

The run: tiny CoReSAC on the toy env, 240 agent steps, an evaluation and a checkpoint every 80 (at 80, 160 and
240), then the final state. ``posix.replace@_atomic_write`` counts the renames that end each checkpoint file's
atomic write and ``posix.fsync`` the flushes before them: checkpoint 80 (buffer, RNG state, zip, manifest: 1-4),
160 (5-8), 240 (9-12), the final RNG state, buffer and manifest (13-15, after rl_zoo3's ``save_trained_model`` wrote
the final model); ``posix.replace@_move_evaluations`` counts the writes of evaluations.npz (1-3, each before the
checkpoint at its step).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from train_runs import NAME, TESTS, TINY, run_process, seeded_argv, train_command, write_conf

EVALUATIONS = [80, 160, 240]

#: (moment, the newest complete checkpoint when it strikes)
MOMENTS = [
    *[(f"posix.fsync:{k}", 80) for k in (5, 6, 7, 8)],  # inside each write of checkpoint 160, before its rename
    # At each rename (the manifest's, 8, completes it once done):
    *[(f"posix.replace@_atomic_write:{k}", 80) for k in (5, 6, 7, 8)],
    ("evaluate_policy:2", 80),  # inside the evaluation at 160
    ("posix.replace@_move_evaluations:2", 80),  # writing that evaluation, before the checkpoint at the same step
    ("gradient_update:7", 160),  # between checkpoints, inside an update (at step 180)
    ("evaluate_policy:3", 160),  # inside the last evaluation
    ("posix.replace@_move_evaluations:3", 160),  # writing it
    *[(f"posix.fsync:{k}", 160) for k in (9, 10, 11, 12)],  # inside each write of checkpoint 240
    *[(f"posix.replace@_atomic_write:{k}", 160) for k in (9, 10, 11, 12)],  # at each rename
    ("save_trained_model:1", 240),  # the final save starts: the run is done but not saved as finished
    *[(f"posix.fsync:{k}", 240) for k in (13, 14, 15)],  # inside the final RNG state, buffer and manifest writes
]
#: Run by default; the rest with -m slow.
QUICK = {"posix.replace@_atomic_write:7", "posix.replace@_move_evaluations:2", "posix.fsync:14"}

#: Inside an evaluation, mid-episode: the 5th of the 20 actions of the evaluation at 160 (the one at 80 takes 20).
MID_EVALUATION = "predict@evaluate_policy:25"
#: The signals a scheduler (SIGTERM) and a user (SIGINT, Ctrl-C) send, at every moment above and mid-evaluation.
SIGNALS = [signal.SIGTERM, signal.SIGINT]
#: Run by default: SIGTERM and Ctrl-C inside an evaluation, and SIGTERM in the last one (the resume then has no
#: step left to train, only that evaluation and the final save).
QUICK_SIGNALS = {
    (MID_EVALUATION, signal.SIGTERM),
    (MID_EVALUATION, signal.SIGINT),
    ("evaluate_policy:3", signal.SIGTERM),
}


def _conf(tmp_path: Path) -> Path:
    entry = {
        **TINY["coresac"],
        "n_timesteps": 240,
        "eval_freq": 80,
        "save_freq": 80,
        "n_eval_episodes": 1,
        "env_kwargs": {**TINY["coresac"]["env_kwargs"], "episode_length": 20},
    }
    return write_conf(tmp_path, entry)


@pytest.mark.parametrize(
    "moment, complete", [pytest.param(m, c, marks=() if m in QUICK else pytest.mark.slow) for m, c in MOMENTS]
)
def test_a_kill_at_any_moment_resumes_losing_at_most_the_steps_since_the_last_checkpoint(moment, complete, tmp_path):
    from sb3_core.zoo import plot
    from sb3_core.zoo.checkpoint import latest_checkpoint
    from sb3_core.zoo.runs import checkpoint_step
    from sb3_core.zoo.safe_files import load_yaml

    logs, run = tmp_path / "logs", tmp_path / "logs" / "coresac" / f"{NAME}_1"
    killed = run_process(
        [
            sys.executable,
            str(TESTS / "kill_at.py"),
            moment,
            *seeded_argv("coresac", logs, "-conf", str(_conf(tmp_path))),
        ],
        timeout=300,
    )
    assert killed.returncode == -signal.SIGKILL, f"{moment} never struck:\n{killed.stderr[-2000:]}"
    assert checkpoint_step(latest_checkpoint(run)) == complete  # the newest complete state is intact

    resumed = run_process(train_command(seeded_argv("coresac", logs, "-i", str(run))), timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    second = logs / "coresac" / f"{NAME}_2"
    args = load_yaml(second / NAME / "args.yml")
    assert args["resume_step"] == complete and args["seed"] == 3  # nothing lost beyond the last complete state
    assert "Loading replay buffer" in resumed.stdout and "Restored RNG states" in resumed.stdout
    assert list(np.load(second / "evaluations.npz")["timesteps"]) == EVALUATIONS  # none lost, none twice
    assert (second / f"{NAME}.complete").is_file()

    plot.run([str(run), str(second), "-o", str(tmp_path / "c.png"), "--csv", str(tmp_path / "c.csv")])
    rows = (tmp_path / "c.csv").read_text().splitlines()
    assert len(rows) == 1 + len(EVALUATIONS) and rows[-1].split(",")[1] == str(EVALUATIONS[-1])  # toy: repeat 1


def _signal_moments() -> list:
    moments = [m for m, _ in MOMENTS] + [MID_EVALUATION]
    return [
        pytest.param(m, s, id=f"{m}/{s.name}", marks=() if (m, s) in QUICK_SIGNALS else pytest.mark.slow)
        for m in moments
        for s in SIGNALS
    ]


@pytest.mark.parametrize("moment, signum", _signal_moments())
def test_a_signal_at_any_moment_resumes_with_every_evaluation_once(moment, signum, tmp_path):
    from sb3_core.zoo.checkpoint import latest_checkpoint
    from sb3_core.zoo.runs import checkpoint_step
    from sb3_core.zoo.safe_files import load_yaml

    logs, run = tmp_path / "logs", tmp_path / "logs" / "coresac" / f"{NAME}_1"
    command = [
        sys.executable,
        str(TESTS / "kill_at.py"),
        f"{moment}/{signum.name}",
        *seeded_argv("coresac", logs, "-conf", str(_conf(tmp_path))),
    ]
    # SIGINT back to its default: a shell without job control starts background jobs with it ignored.
    stopped = run_process(command, timeout=300, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert stopped.returncode == 128 + signum, f"{moment}: exit {stopped.returncode}\n{stopped.stderr[-2000:]}"
    assert "Traceback" not in stopped.stderr, stopped.stderr[-3000:]
    state = checkpoint_step(latest_checkpoint(run))  # the state written on the way out, or the newest before
    assert state is not None and state >= dict(MOMENTS).get(moment, 80)

    resumed = run_process(train_command(seeded_argv("coresac", logs, "-i", str(run))), timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    second = logs / "coresac" / f"{NAME}_2"
    assert load_yaml(second / NAME / "args.yml")["resume_step"] == state
    assert list(np.load(second / "evaluations.npz")["timesteps"]) == EVALUATIONS  # none lost, none twice
    assert (second / f"{NAME}.complete").is_file()
