"""Run folders in rl_zoo3's log layout (no rl_zoo3 needed): the one module that knows it. Every other tool finds
runs, their models, steps and recorded settings through these functions.

A run folder is ``{log_folder}/{algo}/{EnvName}_{k}/`` (``EnvName`` is the ID with ``/`` replaced by ``-``), with
the final ``{EnvName}.zip`` (:func:`final_model`), ``best_model.zip``, ``rl_model_{N}_steps.zip`` checkpoints
(:data:`CHECKPOINT_ZIP`), ``evaluations.npz`` and ``{EnvName}/args.yml``/``config.yml`` (:func:`settings_file`;
``sb3_core.zoo.train`` records the merged env kwargs in both). The files rl_zoo3 writes with ``yaml.dump`` are read
with the safe loader of :mod:`sb3_core.zoo.safe_files` (plain data, OrderedDict tags): a folder may be someone
else's.
"""

from __future__ import annotations

import glob
import inspect
import os
import re
from pathlib import Path
from typing import Any

from sb3_core.zoo.config_files import ConfigError
from sb3_core.zoo.hyperparams import algorithm_class
from sb3_core.zoo.safe_files import UnsafeFileError, load_yaml
from sb3_core.zoo.signatures import init_signature

#: Replay capacity when a model is loaded only to act.
INFERENCE_BUFFER_SIZE = 64


#: A checkpoint's model zip, ``{prefix}_{N}_steps.zip`` (SB3's ``CheckpointCallback`` names, which ours keep).
CHECKPOINT_ZIP = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")
#: The prefix of the checkpoints ``sb3_core.zoo.train`` writes (SB3's ``CheckpointCallback`` default).
CHECKPOINT_PREFIX = "rl_model"
#: A finished run's resumable state beside its final model: rl_zoo3's ``--save-replay-buffer`` name, and the RNG
#: states that go with it.
FINAL_REPLAY_BUFFER, FINAL_RNG_STATE = "replay_buffer.pkl", "rng_state.pkl"
#: The periodic evaluations (SB3's ``EvalCallback`` file) and the model it keeps of the best of them.
EVALUATIONS_FILE, BEST_MODEL = "evaluations.npz", "best_model.zip"
#: The logger's rows, one per log interval (:class:`sb3_core.zoo.callbacks.CSVLoggerCallback`).
PROGRESS_FILE = "progress.csv"


def checkpoint_files(folder: str | os.PathLike, steps: int, prefix: str = CHECKPOINT_PREFIX) -> dict[str, Path]:
    """The three paths of the checkpoint at ``steps`` agent steps.

    :param folder: the run folder.
    :param steps: agent steps (``model.num_timesteps``) at the checkpoint.
    :param prefix: file name prefix.
    :return: ``{"model": ..., "replay_buffer": ..., "rng_state": ...}``.
    """
    folder = Path(folder)
    return {
        "model": folder / f"{prefix}_{steps}_steps.zip",
        "replay_buffer": folder / f"{prefix}_replay_buffer_{steps}_steps.pkl",
        "rng_state": folder / f"{prefix}_rng_state_{steps}_steps.pkl",
    }


def final_state_files(run: str | os.PathLike) -> dict[str, Path]:
    """The replay buffer and RNG state of a finished run's final model (``replay_buffer.pkl``, ``rng_state.pkl``)."""
    return {"replay_buffer": Path(run) / FINAL_REPLAY_BUFFER, "rng_state": Path(run) / FINAL_RNG_STATE}


def files_of_model(model_path: str | os.PathLike) -> dict[str, Path]:
    """The state files that belong to a model zip: a checkpoint's own (:func:`checkpoint_files`), or for any other
    zip (a final model) those of :func:`final_state_files` beside it.

    :param model_path: a ``{prefix}_{N}_steps.zip`` checkpoint, or a final model zip.
    :return: ``{"model": ..., "replay_buffer": ..., "rng_state": ...}``.
    """
    path = Path(model_path)
    match = CHECKPOINT_ZIP.match(path.name)
    if match and not match["prefix"].endswith(("_replay_buffer", "_rng_state")):
        return checkpoint_files(path.parent, int(match["steps"]), match["prefix"])
    return {"model": path, **final_state_files(path.parent)}


def checkpoint_zips(folder: str | os.PathLike, prefix: str = CHECKPOINT_PREFIX) -> list[tuple[int, Path]]:
    """Every checkpoint model zip of a run folder with its step, fewest steps first (complete or not: see
    :func:`sb3_core.zoo.checkpoint.latest_checkpoint` for the newest complete one)."""
    found = []
    for name in glob.glob(os.path.join(glob.escape(str(folder)), f"{prefix}_*_steps.zip")):
        match = CHECKPOINT_ZIP.match(os.path.basename(name))
        if match and match["prefix"] == prefix:
            found.append((int(match["steps"]), Path(name)))
    return sorted(found)


def state_pickles(folder: str | os.PathLike, key: str, prefix: str = CHECKPOINT_PREFIX) -> list[tuple[int, Path]]:
    """The checkpoints' ``key`` files (``replay_buffer`` or ``rng_state``) of a run folder, with their steps."""
    pattern = re.compile(rf"{re.escape(prefix)}_{key}_(\d+)_steps\.pkl")
    found = []
    for name in glob.glob(os.path.join(glob.escape(str(folder)), f"{prefix}_{key}_*_steps.pkl")):
        match = pattern.fullmatch(os.path.basename(name))
        if match:
            found.append((int(match[1]), Path(name)))
    return sorted(found)


def env_name(env_id: str) -> str:
    """rl_zoo3's folder name for an ID (``DCS/x-v0`` -> ``DCS-x-v0``)."""
    return env_id.replace("/", "-")


def final_model(run: str | os.PathLike, env_id: str) -> Path:
    """The final model of a run folder, ``{run}/{EnvName}.zip`` (it may not exist)."""
    return Path(run) / f"{env_name(env_id)}.zip"


def settings_file(run: str | os.PathLike, env_id: str, name: str) -> Path:
    """A file rl_zoo3 records the run's settings in: ``{run}/{EnvName}/{name}`` (``args.yml``, ``config.yml``)."""
    return Path(run) / env_name(env_id) / name


def vec_normalize_file(run: str | os.PathLike, env_id: str) -> Path:
    """A run's ``VecNormalize`` statistics, where rl_zoo3 keeps them: ``{run}/{EnvName}/vecnormalize.pkl``."""
    return settings_file(run, env_id, "vecnormalize.pkl")


def run_env_name(run: str | os.PathLike) -> str:
    """The ``EnvName`` of a run folder ``{EnvName}_{k}`` (its name when it has no ``_{k}``)."""
    return re.sub(r"_\d+$", "", Path(run).name)


def run_number(run: str | os.PathLike) -> int:
    """The ``k`` of a run folder ``{EnvName}_{k}`` (0 when its name has none)."""
    match = re.search(r"_(\d+)$", Path(run).name)
    return int(match[1]) if match else 0


def run_folders(algo_dir: str | os.PathLike, env_id: str, with_evaluations: bool = False) -> list[Path]:
    """The ``{EnvName}_{k}`` run folders under an algorithm folder, oldest (lowest ``k``) first.

    :param algo_dir: ``{log_folder}/{algo}``.
    :param env_id: the env ID (or its folder name).
    :param with_evaluations: only folders holding an ``evaluations.npz``.
    """
    algo_dir, name = Path(algo_dir), env_name(env_id)
    found = []
    for path in algo_dir.glob(f"{glob.escape(name)}_*") if algo_dir.is_dir() else []:
        match = re.fullmatch(rf"{re.escape(name)}_(\d+)", path.name)
        if match and path.is_dir() and (not with_evaluations or (path / EVALUATIONS_FILE).is_file()):
            found.append((int(match[1]), path))
    return [path for _, path in sorted(found)]


def find_run(folder: str | os.PathLike, algo: str, env_id: str, exp_id: int = 0) -> Path:
    """The run folder ``{folder}/{algo}/{EnvName}_{exp_id}``; ``exp_id=0`` picks the newest.

    :raises ConfigError: no such run.
    """
    base = Path(folder) / algo
    if exp_id == 0:
        runs = run_folders(base, env_id)
        if not runs:
            raise ConfigError(f"no run of {algo} on {env_id} under {base}")
        return runs[-1]
    run = base / f"{env_name(env_id)}_{exp_id}"
    if not run.is_dir():
        raise ConfigError(f"run folder {run} not found")
    return run


def checkpoint_step(model_path: str | os.PathLike) -> int | None:
    """The step count in a checkpoint's name (``rl_model_{N}_steps.zip`` -> N), or ``None`` for other names."""
    match = CHECKPOINT_ZIP.match(Path(model_path).name)
    return int(match["steps"]) if match else None


def saved_step(model_path: str | os.PathLike) -> int | None:
    """The step count a model zip was saved at (``num_timesteps`` in SB3's ``data`` member), ``None`` if unreadable.

    A final model's name carries no step (``{ID}.zip``), but SB3 saves the counter inside it; nothing is loaded.
    """
    import json
    import zipfile

    try:
        with zipfile.ZipFile(model_path) as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile):
        return None


def model_step(model_path: str | os.PathLike) -> int | None:
    """The agent step a model zip stands at: a checkpoint's from its name, any other's from inside it
    (:func:`saved_step`); ``None`` when neither tells."""
    step = checkpoint_step(model_path)
    return step if step is not None else saved_step(model_path)


def find_model(run: Path, env_id: str, load_best: bool = False, load_checkpoint: int | None = None) -> Path:
    """The model zip of a run: final (default), ``best_model.zip``, or the checkpoint at ``load_checkpoint`` steps."""
    if load_best:
        path = run / BEST_MODEL
    elif load_checkpoint is not None:
        path = checkpoint_files(run, load_checkpoint)["model"]
    else:
        path = final_model(run, env_id)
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
            from sb3_core.model_file import ACCEPTED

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
    for path in _settings_files(run):
        try:
            data = dict(read_settings(path) or {})
        except UnsafeFileError as e:
            raise ConfigError(str(e)) from None
        for key in (
            "env",
            "algo",
            "seed",
            "env_kwargs",
            "eval_env_kwargs",
            "frame_stack",
            "eval_freq",
            "trained_agent",
            "continues_run",
            "resume_step",
        ):
            if data.get(key) is not None:
                settings[key] = data[key]
        if path.name == "config.yml":
            settings["config"] = data
    return settings


def read_settings(path: str | os.PathLike) -> Any:
    """One recorded settings file (``args.yml``, ``config.yml``: rl_zoo3's ``yaml.dump`` output with OrderedDict
    tags), read as data with :func:`~sb3_core.zoo.safe_files.load_yaml`: the folder may be someone else's.

    :raises UnsafeFileError: it holds a tag that would build anything but data; ``OSError``, ``yaml.YAMLError``.
    """
    return load_yaml(path)


def _settings_files(run: Path) -> list[Path]:
    """The settings files of a run folder, each folder's ``config.yml`` before its ``args.yml`` (so that the command
    line's values, which ``args.yml`` records, win)."""
    if not run.is_dir():
        return []
    return [
        sub / name
        for sub in run.iterdir()
        if sub.is_dir()
        for name in ("config.yml", "args.yml")
        if (sub / name).is_file()
    ]


def target_timesteps(run: Path) -> int | None:
    """The ``n_timesteps`` a run trains to: ``-n`` from its ``args.yml``, else its ``config.yml`` entry."""
    recorded: dict[str, int] = {}
    for path in _settings_files(run):  # args.yml last: a -n given on the command line wins
        value = (read_settings(path) or {}).get("n_timesteps")
        if value is not None and int(float(value)) > 0:
            recorded[path.name] = int(float(value))
    return recorded.get("args.yml", recorded.get("config.yml"))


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
    children: dict[Path, Path] = {}
    for sibling in run_folders(run.parent, run_env_name(run)):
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
    for root, _, files in os.walk(os.fspath(folder)):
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

    entry_point = gym.spec(env_id).entry_point
    if entry_point is None:
        raise ConfigError(f"{env_id} is registered without an entry point")
    # a "module:name" string or the creator itself, as gym.make takes it
    creator = gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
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


def load_model(
    algo: str, path: str | os.PathLike, device: str = "auto", policy_kwargs: dict[str, Any] | None = None
) -> Any:
    """Load a model to act with: a tiny replay buffer and no learning-rate schedule (neither is needed), and
    nothing of the zip unpickled (:func:`sb3_core.save_util.safe_custom_objects`): the file may be someone else's.

    :param policy_kwargs: the run's ``policy_kwargs``, used where the zip pickled them (they held a class).
    :raises ConfigError: the file is missing, not a zip or damaged, or holds a pickled entry that cannot be
        replaced (one line naming it), for every algorithm.
    """
    from sb3_core.model_file import ModelFileError, load_checked
    from sb3_core.save_util import safe_custom_objects

    cls = algorithm_class(algo)
    kwargs: dict[str, Any] = {"verbose": 0}
    if "buffer_size" in init_signature(cls).parameters:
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
