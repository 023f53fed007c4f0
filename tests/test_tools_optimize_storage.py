"""``-optimize`` with several workers: two ``sb3_core.zoo.train`` processes share one Optuna study through rl_zoo3's
``--storage`` (a journal file), each adding its trials to it."""

from __future__ import annotations

import re
import subprocess

import optuna

from train_runs import environ, process_argv, train_command, write_conf

TRIALS_PER_WORKER = 1


def test_two_workers_share_one_study_through_a_journal_file(tmp_path):
    entry = {
        "policy": "MlpPolicy",
        "n_timesteps": 100,
        "buffer_size": 2000,
        "learning_starts": 50,
        "policy_kwargs": "dict(net_arch=[16])",
        "env_kwargs": {"height": 8, "width": 8},
    }
    conf = write_conf(tmp_path, entry)
    storage = tmp_path / "study.log"  # rl_zoo3 opens a path ending in .log as an Optuna JournalStorage
    argv = process_argv(
        "sac",
        tmp_path / "logs",
        "-conf",
        str(conf),
        "--num-threads",
        "1",
        "--eval-episodes",
        "1",
        "-optimize",
        "--storage",
        str(storage),
        "--study-name",
        "toy",
        "--n-trials",
        str(TRIALS_PER_WORKER),
        "--n-evaluations",
        "1",
        "--n-startup-trials",
        "1",
        "--no-optim-plots",
    )
    workers = [
        subprocess.Popen(
            train_command(argv), env=environ(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        for _ in range(2)
    ]
    outputs = [worker.communicate(timeout=300)[0] for worker in workers]
    for worker, output in zip(workers, outputs):
        assert worker.returncode == 0, output[-3000:]

    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    study = optuna.load_study(study_name="toy", storage=journal)
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    finished = [t for t in study.trials if t.state in done]
    assert len(finished) == 2 * TRIALS_PER_WORKER == len(study.trials)
    # Each worker ran its own trials of the one study (Optuna numbers trials across the whole study).
    numbers = [{int(n) for n in re.findall(r"Trial (\d+) (?:finished|pruned)", output)} for output in outputs]
    assert all(len(n) == TRIALS_PER_WORKER for n in numbers), outputs
    assert numbers[0].isdisjoint(numbers[1]) and numbers[0] | numbers[1] == {t.number for t in study.trials}
