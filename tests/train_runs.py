"""Small ``sb3_core.zoo.train`` runs on the toy env, shared by the tools' tests: tiny hyperparameters, the ``-conf``
file, the command lines (in this process or in a subprocess) and what a test reads back from a run.

Imported by name (``from train_runs import TINY``), as ``pixel_toy_envs`` and ``kill_at`` are: ``tests/`` has no
``__init__.py``, so pytest puts it on ``sys.path``; a subprocess gets it through ``environ()``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from test_zoo_toy_env import TOY_ID

TESTS = Path(__file__).resolve().parent
#: The toy env's name in run folders (rl_zoo3 replaces the ID's "/" with "-"): ``logs/ALGO/{NAME}_1/{NAME}.zip``.
NAME = "ZooToy-pixel-target-v0"
#: What a ``train`` that did not import this module needs to know the toy ID.
TOY_PACKAGE = ["--gym-packages", "test_zoo_toy_env"]

#: Entries that train in seconds on the toy env: SAC on 8x8 frames, CoReSAC on 24x24 (its crop needs 20).
TINY: dict[str, dict[str, Any]] = {
    "sac": {
        "policy": "MlpPolicy",
        "buffer_size": 2000,
        "learning_starts": 100,
        "batch_size": 16,
        "train_freq": 4,
        "policy_kwargs": {"net_arch": [16]},
        "env_kwargs": {"height": 8, "width": 8},
    },
    "coresac": {
        "policy": "CnnPolicy",
        "buffer_size": 2000,
        "learning_starts": 100,
        "batch_size": 4,
        "sequence_length": 4,
        "update_ratio": 0.1,
        "policy_kwargs": {
            "net_arch": [16],
            "decoder_sizes": [16],
            "reward_sizes": [16],
            "inverse_dynamics_sizes": [16],
            "features_extractor_kwargs": {
                "crop_size": 20,
                "feature_dim": 8,
                "cnn_channels": 4,
                "deterministic_dim": 8,
                "stochastic_dim": 4,
                "obs_mlp_sizes": [8],
                "gru_mlp_sizes": [8],
                "prior_sizes": [8],
                "posterior_sizes": [8],
            },
        },
        "env_kwargs": {"height": 24, "width": 24},
    },
}


def write_conf(folder: Path, entry: dict[str, Any], env_id: str = TOY_ID) -> Path:
    """Write a ``-conf`` file holding one entry.

    :param folder: where to write ``conf.yml`` (an existing one is replaced).
    :param entry: the hyperparameters.
    :param env_id: the env the entry is for.
    :return: the file's path.
    """
    conf = folder / "conf.yml"
    conf.write_text(yaml.safe_dump({env_id: entry}))
    return conf


def no_update_conf(folder: Path, env_id: str = TOY_ID, **extra: Any) -> Path:
    """A tiny CoReSAC ``-conf`` file whose ``learning_starts`` lies beyond the run: no update, so a run of a few
    hundred steps takes seconds; 20-step episodes, one evaluation episode on the validation split.

    :param folder: where to write ``conf.yml``.
    :param env_id: the env the entry is for.
    :param extra: entries added to (or replacing) these.
    :return: the file's path.
    """
    entry = {
        **TINY["coresac"],
        "learning_starts": 10_000,  # no updates: the plumbing is under test, not learning
        "env_kwargs": {**TINY["coresac"]["env_kwargs"], "episode_length": 20},
        "eval_env_kwargs": {"split": "validation"},
        "n_eval_episodes": 1,
        **extra,
    }
    return write_conf(folder, entry, env_id)


def toy_argv(algo: str, logs: Path, *extra: str, env_id: str = TOY_ID) -> list[str]:
    """``train``'s arguments for a run of ``algo`` on the toy env, in this process (which registered the toy ID).

    :param algo: the algorithm.
    :param logs: the ``-f`` folder.
    :param extra: further arguments, after these.
    :param env_id: the env (a toy ID registered in this process).
    :return: the arguments, without the program.
    """
    return ["--algo", algo, "--env", env_id, "-f", str(logs), *extra]


def process_argv(algo: str, logs: Path, *extra: str, env_id: str = TOY_ID) -> list[str]:
    """``toy_argv`` with the package that registers the toy ID, for a ``train`` in another process.

    :param algo: the algorithm.
    :param logs: the ``-f`` folder.
    :param extra: further arguments, after these.
    :param env_id: the env.
    :return: the arguments, without the program.
    """
    return toy_argv(algo, logs, *TOY_PACKAGE, *extra, env_id=env_id)


def seeded_argv(algo: str, logs: Path, *extra: str) -> list[str]:
    """``process_argv`` with the resume tests' seed (3) and one torch thread.

    :param algo: the algorithm.
    :param logs: the ``-f`` folder.
    :param extra: further arguments, after these.
    :return: the arguments, without the program.
    """
    return process_argv(algo, logs, "--seed", "3", "--num-threads", "1", *extra)


def train_command(argv: list[str]) -> list[str]:
    """``python -m sb3_core.zoo.train ARGV`` with this interpreter.

    :param argv: the arguments.
    :return: the command line.
    """
    return [sys.executable, "-m", "sb3_core.zoo.train", *argv]


def toy_command(algo: str, conf: Path, logs: Path, *extra: str) -> list[str]:
    """A ``train`` subprocess on ``conf``: seed 3, one torch thread, one evaluation episode.

    :param algo: the algorithm.
    :param conf: the ``-conf`` file.
    :param logs: the ``-f`` folder.
    :param extra: further arguments, after these.
    :return: the command line.
    """
    return train_command(seeded_argv(algo, logs, "-conf", str(conf), "--eval-episodes", "1", *extra))


def environ() -> dict[str, str]:
    """This process's environment with ``tests/`` on ``PYTHONPATH``, where a subprocess finds ``test_zoo_toy_env``.

    :return: the environment for ``subprocess``.
    """
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}


def run_process(command: list[str], timeout: float = 240, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    """Run ``command`` to its end in ``environ()``, its output captured as text.

    :param command: the command line.
    :param timeout: seconds before ``subprocess.TimeoutExpired``.
    :param kwargs: further ``subprocess.run`` arguments (``preexec_fn``).
    :return: the finished process.
    """
    return subprocess.run(command, env=environ(), capture_output=True, text=True, timeout=timeout, **kwargs)


def train_toy(root: Path, algo: str, entry: dict[str, Any], *extra: str) -> Path:
    """Train ``algo`` on the toy env in this process, seed 1, from ``root/conf.yml`` into ``root/logs``.

    :param root: the folder for the config and the logs.
    :param algo: the algorithm.
    :param entry: the hyperparameters.
    :param extra: further ``train`` arguments.
    :return: the run's folder, ``root/logs/ALGO/{NAME}_1``.
    """
    from sb3_core.zoo import train

    conf = write_conf(root, entry)
    train.main(["--algo", algo, "--env", TOY_ID, "-conf", str(conf), "-f", str(root / "logs"), "--seed", "1", *extra])
    return root / "logs" / algo / f"{NAME}_1"


def train_output(capsys: pytest.CaptureFixture[str], argv: list[str], exit_code: int = 0) -> str:
    """Run ``train`` in this process with the toy package allowed.

    :param capsys: pytest's fixture, to read the output.
    :param argv: the arguments (``TOY_PACKAGE`` is added).
    :param exit_code: the status it must end with (130 after Ctrl-C); 0: it must return.
    :return: what it printed to stdout.
    """
    from sb3_core.zoo import train

    if exit_code:
        with pytest.raises(SystemExit) as exc:
            train.main([*argv, *TOY_PACKAGE])
        assert exc.value.code == exit_code
    else:
        train.main([*argv, *TOY_PACKAGE])
    return capsys.readouterr().out


def experiment_manager(tmp_path: Path, env_id: str, config: Path, seed: int, verbose: int, **options: Any) -> Any:
    """A ``CoreExperimentManager`` built directly, as ``sb3_core.zoo.train`` builds it for rl_zoo3: ``sac`` on
    ``env_id`` with ``config``, logging under ``tmp_path/logs``.

    :param options: the other constructor arguments (``eval_freq``, ``env_kwargs``, ``explicit_cli``, ...).
    """
    import argparse

    from sb3_core.zoo import cli
    from sb3_core.zoo.experiment import CoreExperimentManager

    cli.register_algorithms()
    args = argparse.Namespace(algo="sac", env=env_id, seed=seed)
    return CoreExperimentManager(
        args,
        "sac",
        env_id,
        str(tmp_path / "logs"),
        config=str(config),
        seed=seed,
        log_interval=-1,
        verbose=verbose,
        **options,
    )


def exit_line(capsys: pytest.CaptureFixture[str], call: Callable[[], object]) -> str:
    """Call a tool that must stop with a non-zero status; the last line it wrote to stderr.

    :param capsys: pytest's fixture, to read the output.
    :param call: the tool's call.
    :return: the line, stripped.
    """
    with pytest.raises(SystemExit) as exc:
        call()
    assert exc.value.code != 0
    return capsys.readouterr().err.strip().splitlines()[-1]


def episodes_logged(monitor: Path) -> int:
    """Episodes a run's ``0.monitor.csv`` holds so far (0 before the file is there).

    :param monitor: the file.
    :return: the count.
    """
    return max(len(monitor.read_text().splitlines()) - 2, 0) if monitor.is_file() else 0
