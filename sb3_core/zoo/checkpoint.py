"""Resumable checkpoints: model (with every optimizer), replay buffer, RNG states and step count, written atomically.

One checkpoint at ``N`` agent steps is three files in the run folder, named like SB3's ``CheckpointCallback``
(so rl_zoo3's ``enjoy --load-checkpoint N`` finds the model):

* ``rl_model_{N}_steps.zip``: ``model.save`` (policy, all optimizers listed by ``_get_torch_save_params``,
  ``num_timesteps``, ``_n_updates``, ``_episode_num``);
* ``rl_model_replay_buffer_{N}_steps.pkl``: ``model.save_replay_buffer``;
* ``rl_model_rng_state_{N}_steps.pkl``: Python, NumPy, torch (and CUDA) global RNG states and the action space's.

Each file is written to a temporary name, flushed to disk and renamed, then a manifest
``rl_model_{N}_steps.complete`` (JSON: the step and the three file names) is written the same way, last: a process
killed at any moment (SIGKILL) leaves either a complete checkpoint or none, and only a state whose manifest names
files that all exist counts (:func:`is_complete`). No complete state is deleted before a newer one is complete. A
save that fails (a full disk) or is interrupted removes the files it had written; what a killed save leaves
(``.*.tmp`` files, a buffer without its manifest) is deleted by the next :func:`prune_checkpoints`.

A finished run's resumable state sits next to its final model, under rl_zoo3's ``--save-replay-buffer`` name:
``replay_buffer.pkl`` and ``rng_state.pkl`` (:func:`save_final_state`), with its manifest ``{ID}.complete``, so
``train -i RUN/{ID}.zip -n MORE`` continues it. Which saved state a run folder resumes from is decided here, once
(:func:`newest_state`); the file names are the run folder's layout (:mod:`sb3_core.zoo.runs`).

A continuation restores all of the above but not the envs: they are made afresh and seeded ``seed + step``
(:mod:`sb3_core.zoo.experiment`), so the episode in progress restarts (CoReSAC's ``_setup_learn`` closes it in the
buffer) and the continued run is not bit-identical to an uninterrupted one (``learn(..., reset_num_timesteps=False)``
in one process is).
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import pickle
import random
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

# The file names are the run folder's layout, spelled in sb3_core.zoo.runs.
from sb3_core.zoo.runs import (
    CHECKPOINT_PREFIX,
    FINAL_REPLAY_BUFFER,
    checkpoint_files,
    checkpoint_zips,
    files_of_model,
    final_model,
    final_state_files,
    run_env_name,
    state_pickles,
)
from sb3_core.zoo.safe_files import UnsafeFileError, load_pickle


def latest_checkpoint(folder: str | os.PathLike, prefix: str = CHECKPOINT_PREFIX) -> Path | None:
    """The complete checkpoint with the most steps in a run folder, or ``None``.

    :param folder: the run folder (``logs/{algo}/{EnvName}_{k}``).
    :param prefix: file name prefix.
    """
    complete = [path for _, path in checkpoint_zips(folder, prefix) if is_complete(path)]
    return complete[-1] if complete else None


def newest_state(run: str | os.PathLike, env_id: str | None = None) -> Path | None:
    """The model zip whose state a run folder resumes from (``train -i RUN``, and the sweep's resume of a cell):
    the final model when its state is complete (a finished run's, newer than any checkpoint), else the newest
    complete checkpoint, else the final model without its state (a run stopped before its first checkpoint);
    ``None`` when the folder has none of these.

    :param run: the run folder.
    :param env_id: the env ID (names the final model); ``None``: the one the folder's name gives.
    """
    final = final_model(run, env_id or run_env_name(run))
    if is_complete(final):
        return final
    checkpoint = latest_checkpoint(run)
    if checkpoint is not None:
        return checkpoint
    return final if final.is_file() else None


def newest_complete_state(run: str | os.PathLike, env_id: str | None = None) -> Path | None:
    """:func:`newest_state` when that state is complete (its buffer and RNG states are there), else ``None``."""
    state = newest_state(run, env_id)
    return state if state is not None and is_complete(state) else None


# ---------------------------------------------------------------------------------------------------- manifests
#: Suffix of a state's manifest, beside its model zip (``rl_model_{N}_steps.complete``, ``{ID}.complete``).
MANIFEST_SUFFIX = ".complete"


def manifest_path(model_path: str | os.PathLike) -> Path:
    """The manifest of the state whose model is ``model_path``."""
    return Path(model_path).with_suffix(MANIFEST_SUFFIX)


def is_complete(model_path: str | os.PathLike) -> bool:
    """Whether the state of ``model_path`` is complete: its manifest exists, lists the state's own files (those of
    :func:`files_of_model`, beside it, the model among them) and every one of them is there. A manifest that names
    any other file (``/etc/passwd``, ``../other/...``) makes the state incomplete, with one warning line."""
    path = manifest_path(model_path)
    try:
        files = json.loads(path.read_text())["files"]
        listed = dict(files)
    except (OSError, ValueError, KeyError, TypeError):
        return False
    own = {key: own_path.name for key, own_path in files_of_model(model_path).items()}
    foreign = {key: name for key, name in listed.items() if own.get(key) != name}
    if foreign or "model" not in listed:
        _warn_once(
            path,
            f"WARNING: {path} lists {foreign or listed} where the state's own files are {own}: the state is "
            "taken as incomplete (a manifest names only the files beside it)",
        )
        return False
    return all((path.parent / name).is_file() for name in listed.values())


_warned: set[Path] = set()


def _warn_once(manifest: Path, line: str) -> None:
    """Print ``line`` once per manifest and process: the states of a folder are checked many times."""
    if manifest not in _warned:
        _warned.add(manifest)
        print(line)


def _write_manifest(model_path: Path, files: dict[str, Path], steps: int) -> None:
    """Written last and atomically: its presence says that the files it names are complete."""
    record = {"steps": steps, "files": {key: path.name for key, path in files.items()}}
    _atomic_write(manifest_path(model_path), lambda f: f.write(json.dumps(record).encode()))


def rng_state(model: BaseAlgorithm) -> dict[str, Any]:
    """Every RNG the training loop draws from, plus the counters that go with them."""
    state: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        # As arrays, not tensors: a pickled torch tensor is rebuilt through a loader that runs arbitrary code.
        "torch": th.get_rng_state().numpy(),
        "num_timesteps": model.num_timesteps,
        "n_updates": getattr(model, "_n_updates", 0),
        "episode_num": model._episode_num,
    }
    if th.cuda.is_available():
        state["cuda"] = [cuda_state.numpy() for cuda_state in th.cuda.get_rng_state_all()]
    # Warm-up actions come from action_space.sample(), which has its own generator.
    if model.action_space is not None and model.action_space._np_random is not None:
        state["action_space"] = model.action_space.np_random.bit_generator.state
    return state


def restore_rng_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    """Put back the RNG states saved by :func:`rng_state` (after ``load``, which reseeds everything)."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(_byte_tensor(state["torch"]))
    if "cuda" in state and th.cuda.is_available():
        th.cuda.set_rng_state_all([_byte_tensor(cuda_state) for cuda_state in state["cuda"]])
    if "action_space" in state and model.action_space is not None:
        model.action_space.np_random.bit_generator.state = state["action_space"]


def _byte_tensor(value: Any) -> th.Tensor:
    """An RNG state saved as an array (:func:`rng_state`) as the byte tensor torch takes."""
    return th.from_numpy(np.asarray(value, dtype=np.uint8).copy())


def load_replay_buffer(model: BaseAlgorithm, path: str | os.PathLike) -> None:
    """``model.load_replay_buffer(path)`` without running code the pickle may carry: only the classes a replay
    buffer is made of are unpickled (:func:`sb3_core.zoo.safe_files.load_pickle`).

    :raises UnsafeFileError: the file names anything else; nothing of it ran.
    """
    from stable_baselines3.common.buffers import ReplayBuffer

    buffer = load_pickle(path, "replay buffer")
    if not isinstance(buffer, ReplayBuffer):
        raise UnsafeFileError(f"{path}: not a replay buffer (a {type(buffer).__name__})")
    model.replay_buffer = buffer  # type: ignore[attr-defined]
    if not hasattr(buffer, "handle_timeout_termination"):  # as SB3's load_replay_buffer: files of older SB3
        buffer.handle_timeout_termination = False
        buffer.timeouts = np.zeros_like(buffer.dones)
    buffer.device = model.device  # a buffer saved on another device, as SB3 does


def load_vec_normalize(path: str | os.PathLike, venv: Any) -> Any:
    """``VecNormalize.load(path, venv)`` without running code the pickle may carry: only the classes normalization
    statistics are made of are unpickled (:func:`sb3_core.zoo.safe_files.load_pickle`).

    :param path: a run's ``vecnormalize.pkl``.
    :param venv: the vectorised env to normalize.
    :raises UnsafeFileError: the file names anything else, or is not a ``VecNormalize``; nothing of it ran.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    vec_normalize = load_pickle(path, "normalization statistics")
    if not isinstance(vec_normalize, VecNormalize):
        raise UnsafeFileError(f"{path}: not normalization statistics (a {type(vec_normalize).__name__})")
    vec_normalize.set_venv(venv)
    return vec_normalize


def save_checkpoint(
    model: BaseAlgorithm, folder: str | os.PathLike, prefix: str = CHECKPOINT_PREFIX
) -> dict[str, Path]:
    """Write a complete checkpoint of ``model`` at its current step count.

    :param model: an off-policy model (its replay buffer is saved when it has one).
    :param folder: the run folder.
    :param prefix: file name prefix.
    :return: the paths written.
    """
    paths = checkpoint_files(folder, model.num_timesteps, prefix)
    Path(folder).mkdir(parents=True, exist_ok=True)
    with _removed_unless_complete(paths["model"], paths.values()):
        if getattr(model, "replay_buffer", None) is not None:
            _atomic_write(paths["replay_buffer"], model.save_replay_buffer)  # type: ignore[attr-defined]
        _atomic_write(paths["rng_state"], lambda f: pickle.dump(rng_state(model), f))
        _atomic_write(paths["model"], model.save)
        # Last: the manifest marks the checkpoint complete.
        listed = {key: path for key, path in paths.items() if path.is_file()}
        _write_manifest(paths["model"], listed, model.num_timesteps)
    return paths


@contextlib.contextmanager
def _removed_unless_complete(model_path: Path, files: Iterable[Path]) -> Iterator[None]:
    """A state's writes: when one fails (a full disk) or is interrupted, the files already written are removed, so
    that a state that did not complete leaves nothing behind (on a full disk, the space they took). A state that was
    complete before (written again at the same step, as on Ctrl-C right after a checkpoint) is left as it is."""
    complete_before = is_complete(model_path)
    try:
        yield
    except BaseException:
        if not complete_before:
            for path in (*files, manifest_path(model_path)):
                path.unlink(missing_ok=True)
        raise


def save_final_state(model: BaseAlgorithm, folder: str | os.PathLike, model_path: str | os.PathLike) -> dict[str, Path]:
    """Write a finished run's resumable state next to its final model: ``replay_buffer.pkl`` and ``rng_state.pkl``,
    then the manifest that marks the three complete (the model was written before, by rl_zoo3).

    :param model: the trained off-policy model.
    :param folder: the run folder.
    :param model_path: the final model zip (``{folder}/{ID}.zip``).
    :return: the paths written (as :func:`files_of_model` maps the final model).
    """
    from sb3_core.model_file import check_model_file

    paths = final_state_files(folder)
    # The model stays if the rest fails: rl_zoo3's final model, for enjoy and evaluate.
    with _removed_unless_complete(Path(model_path), paths.values()):
        _atomic_write(paths["rng_state"], lambda f: pickle.dump(rng_state(model), f))
        if getattr(model, "replay_buffer", None) is not None:
            _atomic_write(paths["replay_buffer"], model.save_replay_buffer)  # type: ignore[attr-defined]
        check_model_file(model_path)  # rl_zoo3 wrote it in place: it must be whole before the manifest says so
        listed = {"model": Path(model_path), **{key: path for key, path in paths.items() if path.is_file()}}
        _write_manifest(Path(model_path), listed, model.num_timesteps)
    return paths


def prune_checkpoints(folder: str | os.PathLike, keep: int, prefix: str = CHECKPOINT_PREFIX) -> None:
    """Delete the replay buffers and RNG states of all but the ``keep`` newest checkpoints (models are kept), and
    what a killed save left behind (temporary files, a buffer or RNG state whose zip was never written).

    Replay buffers are the large part (GBs at the paper's settings); older model zips stay for ``enjoy``.
    """
    # Only complete states count: a newer zip whose manifest a kill never wrote must not cost the complete one.
    steps = [step for step, path in checkpoint_zips(folder, prefix) if is_complete(path)]
    kept = set(steps[max(len(steps) - keep, 0) :])
    for key in ("replay_buffer", "rng_state"):
        for step, path in state_pickles(folder, key, prefix):
            if step not in kept:
                path.unlink(missing_ok=True)
    # The temporaries of every atomic write: checkpoint files (.NAME.tmp) and evaluations.npz (.evaluations.tmp.npz,
    # np.savez appends .npz), left by a kill mid-write.
    for pattern in (".*.tmp", ".evaluations.tmp.npz"):
        for tmp in glob.glob(os.path.join(glob.escape(str(folder)), pattern)):
            Path(tmp).unlink(missing_ok=True)


def drop_resumable_state(folder: str | os.PathLike, prefix: str = CHECKPOINT_PREFIX) -> None:
    """Delete every replay buffer and RNG state of a run folder (its models stay), once a continuation of it in
    another folder has saved a newer resumable checkpoint: a run keeps one resumable state, however often resumed."""
    prune_checkpoints(folder, keep=0, prefix=prefix)
    final = final_state_files(folder)
    if final["rng_state"].is_file():  # written by save_final_state, not only by rl_zoo3's --save-replay-buffer
        for path in final.values():
            path.unlink(missing_ok=True)


def load_training_state(model: BaseAlgorithm, model_path: str | os.PathLike, verbose: int = 1) -> dict[str, Any] | None:
    """Complete a loaded model from its checkpoint: replay buffer (if not loaded yet) and RNG states.

    :param model: the model returned by ``load(model_path)``.
    :param model_path: the checkpoint zip it was loaded from.
    :param verbose: print what was restored.
    :return: the RNG state mapping, or ``None`` when the checkpoint has none.
    """
    files = files_of_model(model_path)
    buffer = getattr(model, "replay_buffer", None)
    # A checkpoint's own buffer wins over a finished run's replay_buffer.pkl that rl_zoo3 may have loaded already.
    own_buffer = files["replay_buffer"].name != FINAL_REPLAY_BUFFER
    if buffer is not None and (buffer.size() == 0 or own_buffer) and files["replay_buffer"].is_file():
        if verbose:
            print(f"Loading replay buffer {files['replay_buffer']}")
        load_replay_buffer(model, files["replay_buffer"])
        buffer = model.replay_buffer  # type: ignore[attr-defined]
    elif buffer is not None and buffer.size() == 0 and verbose:
        print(f"WARNING: no replay buffer next to {model_path}: resuming with an empty buffer")
    if not files["rng_state"].is_file():
        return None
    state = load_pickle(files["rng_state"], "RNG state")
    restore_rng_state(model, state)
    if verbose:
        print(f"Restored RNG states from {files['rng_state']} (step {state['num_timesteps']})")
    return state


def _atomic_write(path: Path, write: Any) -> None:
    """``write(file)`` into a hidden temporary file, then rename it to ``path``: the old ``path`` (or none) stays
    until the new one is complete. fsync first, so a crash right after the rename cannot leave an empty file."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)  # a full disk mid-write: leave no partial file
        if e.filename is None:  # a failed write() names no file: name the one being written
            raise OSError(e.errno, e.strerror, str(path)) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)  # an exception (Ctrl-C) mid-write: leave no partial file
        raise
