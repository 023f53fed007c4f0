"""Callbacks ``sb3_core.zoo.train`` adds to every run: CSV logs, early log rows, update threads, divergence, resumable
checkpoints and evaluations written atomically. The timing breakdown is in :mod:`sb3_core.zoo.timing`, the ``-P``
progress display in :mod:`sb3_core.zoo.progress_display`.

They are plain SB3 callbacks, usable without rl_zoo3::

    model = CoReSAC("CnnPolicy", StepTimingVecEnv(DummyVecEnv([make_env])))
    model.learn(n, callback=[TrainingProgressCallback(), TimingCallback([ResumableCheckpointCallback(10_000, "run")]),
                             CSVLoggerCallback("run/progress.csv")])

None of them replaces a method of the model, its env, its buffer or another callback: they observe the training
through SB3's callback events, CoReSAC's ``update_observers`` and the env wrapper.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.logger import CSVOutputFormat

from sb3_core.zoo.checkpoint import drop_resumable_state, prune_checkpoints, save_checkpoint
from sb3_core.zoo.runs import BEST_MODEL


class CSVLoggerCallback(BaseCallback):
    """Add a CSV file to the model's logger, next to its other outputs (stdout, TensorBoard).

    Every key the algorithm records (``train/*`` losses, ``time/*``, ``rollout/*``, ``eval/*``) becomes a column; SB3
    rewrites the header when a key first appears. The file is flushed at each dump, so it survives a SIGKILL.

    :param path: the CSV file, e.g. ``logs/coresac/ENV_1/progress.csv``.
    """

    def __init__(self, path: str | os.PathLike, verbose: int = 0):
        super().__init__(verbose)
        self.path = Path(path)
        self._output: CSVOutputFormat | None = None

    def _on_training_start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        formats = self.model.logger.output_formats
        if not any(isinstance(f, CSVOutputFormat) and Path(f.file.name) == self.path for f in formats):
            self._output = CSVOutputFormat(str(self.path))
            formats.append(self._output)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self._output is not None:
            self.model.logger.output_formats.remove(self._output)
            self._output.close()
            self._output = None


class EarlyRowsCallback(BaseCallback):
    """A log row after each of the first episodes' training phases: SB3 writes its first row after ``log_interval``
    (4) episodes, which on a slow task (a door episode is 500 steps, its first updates minutes each) leaves
    ``progress.csv`` and its timing breakdown empty exactly when a user looks to see what a run costs. Listed after
    :class:`TimingCallback`, so the rows carry its ``time/*`` breakdown.

    :param episodes: write a row after each of the episodes before this one (SB3's default ``log_interval``).
    """

    def __init__(self, episodes: int = 4, verbose: int = 0):
        super().__init__(verbose)
        self.episodes = episodes
        self._written: set[int] = set()

    def _on_rollout_start(self) -> None:
        episode = int(getattr(self.model, "_episode_num", 0))
        dumps = hasattr(self.model, "dump_logs") or hasattr(self.model, "_dump_logs")
        if 0 < episode < self.episodes and episode not in self._written and dumps:
            self._written.add(episode)
            # dump_logs is SB3's name from 2.4 on (_dump_logs before).
            (getattr(self.model, "dump_logs", None) or self.model._dump_logs)()

    def _on_step(self) -> bool:
        return True


class UpdateThreadsCallback(BaseCallback):
    """Train with the number of torch threads a file names, read before each training phase, while they are faster;
    act with the run's own.

    A sweep that has more cores than running cells writes the cores each cell may use into this file
    (:func:`sb3_core.zoo.sweep.share_idle_cores`), so the last cells of a grid do not leave cores idle. Only the
    updates take the extra threads: collection and evaluation act on one observation at a time, where a second
    thread gains nothing and slows down a busy machine, so they keep the threads the run started with.

    A core the sweep counts as idle may be busy with work outside it (another sweep, a test run), and then two
    threads wait on each other: a cell measured 9.6 s per update with two threads while other work ran on both
    cores, against about 1 s with one. So the callback times every training phase per update (``_n_updates``) and trains
    with the granted threads only while they are at least 5 % faster than the run's own; every
    :attr:`PROBE_EVERY` phases it trains one phase with each, so a change of load is seen within that many phases.

    :param path: a text file holding a positive integer; missing or unreadable means "the run's own threads".
    """

    #: Phases between two re-measurements of both thread counts.
    PROBE_EVERY = 10
    #: The granted threads must take at most this share of the own threads' seconds per update.
    FASTER = 0.95

    def __init__(self, path: str | os.PathLike, verbose: int = 0):
        super().__init__(verbose)
        self.path = Path(path)
        self._acting_threads = 1
        self._shown: tuple[int, int] | None = None
        self._seconds_per_update: dict[int, float] = {}
        self._phases = 0
        self._phase: tuple[int, float, int] | None = None  # threads, start time, updates at the start
        self._clock = time.perf_counter

    def _on_training_start(self) -> None:
        import torch as th

        self._acting_threads = th.get_num_threads()

    def _read(self) -> int | None:
        try:
            value = int(self.path.read_text().strip())
        except (OSError, ValueError):
            return None
        return value if value > 0 else None

    def _choose(self, granted: int) -> int:
        """The threads of the next training phase: the granted ones while measured faster than the run's own."""
        own = self._acting_threads
        if granted <= own:
            return granted
        self._phases += 1
        probe = self._phases % self.PROBE_EVERY
        if own not in self._seconds_per_update or probe == 1:
            return own
        if granted not in self._seconds_per_update or probe == 2:
            return granted
        faster = self._seconds_per_update[granted] <= self.FASTER * self._seconds_per_update[own]
        return granted if faster else own

    def _on_rollout_end(self) -> None:
        import torch as th

        granted = self._read() or self._acting_threads
        threads = self._choose(granted)
        if (granted, threads) != self._shown:
            # One line per change, so the cell's log says when it took the idle cores, and when it gave them back.
            why = ""
            if threads < granted and len(self._seconds_per_update) > 1:
                times = ", ".join(f"{n} thread(s) {s:.2f}" for n, s in sorted(self._seconds_per_update.items()))
                why = f"; the granted threads were not faster (s/update: {times})"
            print(f"update threads: {threads} ({granted} granted by {self.path}{why})", flush=True)
            self._shown = (granted, threads)
        th.set_num_threads(threads)
        self._phase = (threads, self._clock(), int(getattr(self.model, "_n_updates", 0)))

    def _on_rollout_start(self) -> None:
        import torch as th

        if self._phase is not None:
            threads, started, updates = self._phase
            made = int(getattr(self.model, "_n_updates", 0)) - updates
            if made > 0:
                self._seconds_per_update[threads] = (self._clock() - started) / made
            self._phase = None
        th.set_num_threads(self._acting_threads)

    def _on_training_end(self) -> None:
        # The final evaluation, the save and a later learn() act with the run's own threads again.
        self._on_rollout_start()

    def _on_step(self) -> bool:
        return True


class DivergenceCallback(BaseCallback):
    """Stop training at the first non-finite ``train/*`` value the algorithm logged (SB3's SAC and RADSAC log one
    mean per training phase; CoReSAC checks every update itself): raise
    :class:`~sb3_core.errors.TrainingDivergedError` naming the value and the step, so that nothing diverged is
    saved over the last good checkpoint."""

    def _on_rollout_start(self) -> None:
        import math

        from sb3_core.errors import TrainingDivergedError

        for key, value in self.model.logger.name_to_value.items():
            if key.startswith("train/") and isinstance(value, (int, float)) and not math.isfinite(value):
                raise TrainingDivergedError(
                    f"{key} is {value} after the updates up to agent step "
                    f"{self.model.num_timesteps}: training diverged (learning rates too high, "
                    "or non-finite observations or rewards)"
                )

    def _on_step(self) -> bool:
        return True


class ResumableCheckpointCallback(BaseCallback):
    """Save a complete, resumable checkpoint every ``save_freq`` calls (see :mod:`sb3_core.zoo.checkpoint`).

    Resume with ``python -m sb3_core.zoo.train ... -i RUN/rl_model_{N}_steps.zip`` (or ``-i RUN`` for the newest).

    :param save_freq: calls between checkpoints (agent steps // n_envs).
    :param save_path: the run folder.
    :param name_prefix: file name prefix (SB3's default ``rl_model``).
    :param keep_replay_buffers: keep the replay buffers and RNG states of this many newest checkpoints.
    :param supersedes: the run folder this run continues: its replay buffers and RNG states are deleted once this
        run has saved its first checkpoint (its models stay), so a run resumed many times keeps one replay buffer.
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | os.PathLike,
        name_prefix: str = "rl_model",
        keep_replay_buffers: int = 1,
        verbose: int = 0,
        supersedes: str | os.PathLike | None = None,
    ):
        super().__init__(verbose)
        self.save_freq = save_freq
        self.save_path = Path(save_path)
        self.name_prefix = name_prefix
        self.keep_replay_buffers = keep_replay_buffers
        self.supersedes = None if supersedes is None else Path(supersedes)

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            start = time.perf_counter()
            paths = save_checkpoint(self.model, self.save_path, self.name_prefix)
            prune_checkpoints(self.save_path, self.keep_replay_buffers, self.name_prefix)
            if self.supersedes is not None and self.supersedes.resolve() != self.save_path.resolve():
                drop_resumable_state(self.supersedes, self.name_prefix)
                self.supersedes = None
            self.logger.record("time/checkpoint_s", round(time.perf_counter() - start, 3))
            if self.verbose:
                print(f"Saved resumable checkpoint {paths['model']} ({time.perf_counter() - start:.1f} s)")
        return True


class AtomicEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` whose ``evaluations.npz`` is written to a hidden temporary file and then renamed over
    the old one, so that a kill mid-write leaves the previous curve instead of a truncated zip. A continuation's
    callback, given the curve it continues (:func:`preload_evaluations`), writes it when training starts, so its
    folder holds the whole curve even if it is stopped before its first evaluation; and when that curve lacks the
    evaluation due at the step it resumes at (a signal stopped the run inside it, and the checkpoint of the
    interrupted run was written at that step), it runs that evaluation first (:attr:`redo_at_start`)."""

    #: Set by :func:`preload_evaluations`: the evaluations to write at training start.
    preloaded = False
    #: Set by :func:`preload_evaluations`: evaluate at training start, before the first step.
    redo_at_start = False

    def _on_training_start(self) -> None:
        super()._on_training_start()
        if self.redo_at_start:
            self.redo_at_start = False
            print(f"Evaluating at step {self.num_timesteps}: the evaluation due there was cut short by a signal")
            self._on_step()  # n_calls is the resumed step's: the evaluation is due
        elif self.preloaded:
            write_evaluations(self)

    def _on_step(self) -> bool:
        final, best_folder = self.log_path, self.best_model_save_path
        if final is None:
            return super()._on_step()
        temporary = os.path.join(os.path.dirname(final), ".evaluations.tmp")
        # best_model.zip likewise: SB3 writes it in place; here into a hidden folder, then renamed over the old one.
        staging = None if best_folder is None else os.path.join(best_folder, ".best_model_staging")
        if staging is not None:
            os.makedirs(staging, exist_ok=True)
        self.log_path, self.best_model_save_path = temporary, staging  # np.savez appends .npz to both paths
        try:
            continue_training = super()._on_step()
        except BaseException as e:
            # A write that failed (a full disk) or was interrupted: no partial file stays, and the error names the
            # file (a failed write() names none).
            failed = _discard_partial_writes(staging, best_folder, temporary + ".npz", final + ".npz")
            if isinstance(e, OSError) and e.filename is None and failed is not None:
                raise OSError(e.errno, e.strerror, failed) from None
            raise
        finally:
            self.log_path, self.best_model_save_path = final, best_folder
        if staging is not None:
            _move_best_model(staging, best_folder)  # type: ignore[arg-type]
        if os.path.exists(temporary + ".npz"):
            _move_evaluations(temporary + ".npz", final + ".npz")
        return continue_training


def _discard_partial_writes(staging: str | None, folder: str | None, temporary: str, final: str) -> str | None:
    """Remove what an evaluation's failed or interrupted writes left: the staged best model, the temporary curve.

    :return: the file being written then, by its final name (the best model is saved after the curve, so a staged
        one is it), or ``None`` when neither was.
    """
    staged = None if staging is None else os.path.join(staging, BEST_MODEL)
    if staged is not None and os.path.exists(staged):
        failed: str | None = os.path.join(folder or "", BEST_MODEL)
    else:
        failed = final if os.path.exists(temporary) else None
    for path in (staged, temporary):
        if path is not None:
            with contextlib.suppress(OSError):
                os.remove(path)
    if staging is not None:
        with contextlib.suppress(OSError):
            os.rmdir(staging)
    return failed


def _move_best_model(staging: str, folder: str) -> None:
    if os.path.exists(os.path.join(staging, BEST_MODEL)):
        os.replace(os.path.join(staging, BEST_MODEL), os.path.join(folder, BEST_MODEL))
    with contextlib.suppress(OSError):  # left if a kill cut the save short: the next one reuses it
        os.rmdir(staging)


def _move_evaluations(written: str, final: str) -> None:
    os.replace(written, final)


def write_evaluations(eval_callback: EvalCallback) -> None:
    """Write an ``EvalCallback``'s evaluations so far to its ``evaluations.npz``, atomically (as SB3 writes it at
    each evaluation: ``timesteps``, ``results``, ``ep_lengths`` and ``successes`` when recorded)."""
    if eval_callback.log_path is None:
        return
    extra = {"successes": eval_callback.evaluations_successes} if eval_callback.evaluations_successes else {}
    temporary = os.path.join(os.path.dirname(eval_callback.log_path), ".evaluations.tmp")
    os.makedirs(os.path.dirname(temporary), exist_ok=True)
    try:
        np.savez(
            temporary,
            timesteps=eval_callback.evaluations_timesteps,
            results=eval_callback.evaluations_results,
            ep_lengths=eval_callback.evaluations_length,
            **extra,
        )
    except BaseException as e:
        with contextlib.suppress(OSError):  # a full disk mid-write: leave no partial file
            os.remove(temporary + ".npz")
        if isinstance(e, OSError) and e.filename is None:  # a failed write() names no file
            raise OSError(e.errno, e.strerror, eval_callback.log_path + ".npz") from None
        raise
    _move_evaluations(temporary + ".npz", eval_callback.log_path + ".npz")


def preload_evaluations(eval_callback: EvalCallback, npz_path: str | os.PathLike, up_to_step: int) -> int:
    """Continue a resumed run's ``evaluations.npz``: copy the earlier run's evaluations up to the checkpoint, and
    mark the evaluation due at the checkpoint's step for a redo when the curve lacks it (a signal stopped the run
    inside that evaluation, and the checkpoint written on the way out is at that step).

    :param eval_callback: the new run's callback (before training starts, its ``n_calls`` at the checkpoint's).
    :param npz_path: the interrupted run's ``evaluations.npz``.
    :param up_to_step: the checkpoint's step count; later evaluations (after the checkpoint) are dropped.
    :return: the number of evaluations copied.
    """
    copied = _copy_evaluations(eval_callback, npz_path, up_to_step)
    due = eval_callback.eval_freq > 0 and eval_callback.n_calls % eval_callback.eval_freq == 0
    if due and up_to_step > 0 and up_to_step not in eval_callback.evaluations_timesteps:
        eval_callback.redo_at_start = True  # type: ignore[attr-defined]
    return copied


def _copy_evaluations(eval_callback: EvalCallback, npz_path: str | os.PathLike, up_to_step: int) -> int:
    if not os.path.isfile(npz_path):
        return 0
    from sb3_core.zoo.runs import read_evaluations

    data = read_evaluations(npz_path)
    if data is None:
        print(
            f"WARNING: {npz_path} cannot be read (cut off mid-write?): this continuation's curve starts at its "
            "own evaluations"
        )
        return 0
    keep = data["timesteps"] <= up_to_step
    eval_callback.evaluations_timesteps = [int(t) for t in data["timesteps"][keep]]
    eval_callback.evaluations_results = [list(r) for r in data["results"][keep]]
    eval_callback.evaluations_length = [list(r) for r in data["ep_lengths"][keep]]
    if "successes" in data:
        eval_callback.evaluations_successes = [list(r) for r in data["successes"][keep]]
    if eval_callback.evaluations_results:
        eval_callback.best_mean_reward = float(max(np.mean(r) for r in eval_callback.evaluations_results))
    eval_callback.preloaded = bool(keep.sum())  # type: ignore[attr-defined]
    return int(keep.sum())
