"""Find runs, models and the env kwargs they were trained with, in rl_zoo3's log layout (no rl_zoo3 needed).

A run folder is ``{log_folder}/{algo}/{EnvName}_{k}/`` (``EnvName`` is the ID with ``/`` replaced by ``-``), with
the final ``{EnvName}.zip``, ``best_model.zip``, ``rl_model_{N}_steps.zip`` checkpoints, ``evaluations.npz`` and
``{EnvName}/args.yml``/``config.yml`` (``sb3_core.zoo.train`` records the merged env kwargs in both).
"""

from __future__ import annotations

import glob
import inspect
import os
import re
from pathlib import Path
from typing import Any

from sb3_core.zoo.hyperparams import ConfigError, algorithm_class
from sb3_core.zoo.safe_files import UnsafeFileError, load_yaml

#: Replay capacity when a model is loaded only to act.
INFERENCE_BUFFER_SIZE = 64


def env_name(env_id: str) -> str:
    """rl_zoo3's folder name for an ID (``DCS/x-v0`` -> ``DCS-x-v0``)."""
    return env_id.replace("/", "-")


def find_run(folder: str | os.PathLike, algo: str, env_id: str, exp_id: int = 0) -> Path:
    """The run folder ``{folder}/{algo}/{EnvName}_{exp_id}``; ``exp_id=0`` picks the newest.

    :raises ConfigError: no such run.
    """
    base = Path(folder) / algo
    name = env_name(env_id)
    if exp_id == 0:
        ids = [int(m[1]) for p in base.glob(f"{name}_*") if (m := re.fullmatch(rf"{re.escape(name)}_(\d+)", p.name))]
        if not ids:
            raise ConfigError(f"no run of {algo} on {env_id} under {base}")
        exp_id = max(ids)
    run = base / f"{name}_{exp_id}"
    if not run.is_dir():
        raise ConfigError(f"run folder {run} not found")
    return run


def find_model(run: Path, env_id: str, load_best: bool = False, load_checkpoint: int | None = None) -> Path:
    """The model zip of a run: final (default), ``best_model.zip``, or the checkpoint at ``load_checkpoint`` steps."""
    if load_best:
        path = run / "best_model.zip"
    elif load_checkpoint is not None:
        path = run / f"rl_model_{load_checkpoint}_steps.zip"
    else:
        path = run / f"{env_name(env_id)}.zip"
    if not path.is_file():
        raise ConfigError(f"model {path} not found")
    return path


def resolve_model(args: Any) -> tuple[Path, Path]:
    """The run folder and model file a command line names: ``--model PATH``, or the run found from ``-f``,
    ``--algo``, ``--env`` (or ``--train-env``) and ``--exp-id`` with ``--load-best`` / ``--load-checkpoint``."""
    train_env = args.train_env or args.env
    if args.model:
        model_path = Path(args.model)
        if not model_path.is_file():
            from sb3_core.save_util import ACCEPTED

            raise ConfigError(f"--model {model_path}: no such file; {ACCEPTED}")
        return model_path.parent, model_path
    run = find_run(args.folder, args.algo, train_env, args.exp_id)
    return run, find_model(run, train_env, args.load_best, args.load_checkpoint)


def run_settings(run: Path) -> dict[str, Any]:
    """The run's recorded command-line args (``{EnvName}/args.yml``) merged with its config (``config.yml``).

    :return: a mapping with at least ``env_kwargs``, ``eval_env_kwargs`` and ``frame_stack`` (None: no stacking),
        and ``env``, ``algo``, ``seed``, ``eval_freq``, ``trained_agent`` (rl_zoo3's ``-i``: ``""`` for a fresh
        start), ``continues_run`` (the folder a continuation continues, relative to it) and ``resume_step`` when
        recorded; ``config``: the whole ``config.yml`` mapping.
    """
    settings: dict[str, Any] = {"env_kwargs": {}, "eval_env_kwargs": None, "frame_stack": None}
    for sub in run.iterdir() if run.is_dir() else []:
        if not sub.is_dir():
            continue
        for name in ("config.yml", "args.yml"):
            path = sub / name
            if path.is_file():
                # rl_zoo3's yaml.dump output (OrderedDict tags), read as data: the folder may be someone else's.
                try:
                    data = dict(load_yaml(path) or {})
                except UnsafeFileError as e:
                    raise ConfigError(str(e)) from None
                for key in ("env", "algo", "seed", "env_kwargs", "eval_env_kwargs", "frame_stack", "eval_freq",
                            "trained_agent", "continues_run", "resume_step"):
                    if data.get(key) is not None:
                        settings[key] = data[key]
                if name == "config.yml":
                    settings["config"] = data
    return settings


#: Files every started run has, whether or not it trained (rl_zoo3's record of the command and config).
_SETUP_FILES = frozenset({"config.yml", "args.yml", "command.txt"})


def read_evaluations(npz: str | os.PathLike) -> dict[str, Any] | None:
    """The arrays of an ``evaluations.npz``, or ``None`` when the file is damaged (truncated by a kill)."""
    import zipfile

    import numpy as np

    try:
        with np.load(npz) as data:
            return {key: np.asarray(data[key]) for key in data.files}
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile):
        return None


def continued_run(run: Path) -> Path | None:
    """The run folder ``run`` continues (its ``args.yml``'s ``continues_run``), ``None`` for a fresh start."""
    previous = run_settings(run).get("continues_run")
    if not previous:
        return None
    path = (run / str(previous)).resolve()
    return path if path.is_dir() else None


def newest_continuation(run: Path) -> Path:
    """The newest folder of the chain of continuations that starts at ``run`` (``run`` itself if none continues it).

    Continuations are the sibling folders (``{EnvName}_{k}`` in the same algorithm folder) whose ``args.yml`` names
    the folder before them; the newest is the one that no other continues.
    """
    stem = re.sub(r"_\d+$", "", run.name)
    children: dict[Path, Path] = {}
    for sibling in sorted(run.parent.glob(f"{glob.escape(stem)}_*")):
        if sibling.is_dir() and re.fullmatch(r"\d+", sibling.name[len(stem) + 1 :]):
            try:
                parent = continued_run(sibling)
            except ConfigError:
                continue
            if parent is not None:
                children[parent] = sibling.resolve()
    current, seen = run.resolve(), set()
    while current in children and current not in seen:
        seen.add(current)
        current = children[current]
    return current


def is_empty_run(folder: str | os.PathLike) -> bool:
    """Whether a run folder holds nothing a user could want: only the setup files, monitor files without an episode
    and empty files (what a start that failed or was interrupted before its first episode leaves).

    :param folder: a run folder (``logs/{algo}/{EnvName}_{k}``).
    """
    for root, _, files in os.walk(folder):
        for name in files:
            path = Path(root) / name
            if name in _SETUP_FILES or path.stat().st_size == 0:
                continue
            if name.endswith("monitor.csv") and len(path.read_text(errors="replace").splitlines()) <= 2:
                continue  # the JSON header and the column names only
            return False
    return True


def accepts_kwarg(env_id: str, name: str) -> bool:
    """Whether the env behind ``env_id`` takes the constructor argument ``name``."""
    import gymnasium as gym

    creator = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
    params = inspect.signature(creator).parameters
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def run_policy_kwargs(settings: dict[str, Any]) -> dict[str, Any] | None:
    """The ``policy_kwargs`` a run's ``config.yml`` records (:func:`run_settings`), a string parsed as a literal."""
    from sb3_core.zoo.safe_files import UnsafeFileError, parse_literal

    value = (settings.get("config") or {}).get("policy_kwargs")
    if isinstance(value, str):
        try:
            value = parse_literal(value)
        except UnsafeFileError as e:
            raise ConfigError(f"policy_kwargs in the run's config.yml: {e}") from None
    return dict(value) if isinstance(value, dict) else None


def load_model(algo: str, path: str | os.PathLike, device: str = "auto",
               policy_kwargs: dict[str, Any] | None = None) -> Any:  # fmt: skip
    """Load a model to act with: a tiny replay buffer and no learning-rate schedule (neither is needed), and
    nothing of the zip unpickled (:func:`sb3_core.save_util.safe_custom_objects`): the file may be someone else's.

    :param policy_kwargs: the run's ``policy_kwargs``, used where the zip pickled them (they held a class).
    :raises ConfigError: the file is missing, not a zip or damaged, or holds a pickled entry that cannot be
        replaced (one line naming it), for every algorithm.
    """
    from sb3_core.save_util import ModelFileError, load_checked, safe_custom_objects

    cls = algorithm_class(algo)
    kwargs: dict[str, Any] = {"verbose": 0}
    if "buffer_size" in inspect.signature(cls.__init__).parameters:
        kwargs["buffer_size"] = INFERENCE_BUFFER_SIZE
    try:
        custom_objects = safe_custom_objects(path, cls, policy_kwargs=policy_kwargs)
    except ModelFileError as e:
        raise ConfigError(str(e)) from None
    custom_objects.update(learning_rate=0.0, lr_schedule=lambda _: 0.0)
    try:
        # SB3's own classes (sac, ...) have no checked load: check here, for them as for CoReSAC.
        return load_checked(cls.load, path, device=device, custom_objects=custom_objects, **kwargs)
    except ModelFileError as e:
        raise ConfigError(str(e)) from None
