"""Callbacks ``sb3_core.zoo.train`` adds to every run: CSV logs, a timing breakdown, resumable checkpoints and (``-P``) a
progress display that counts updates too.

They are plain SB3 callbacks, usable without rl_zoo3 (the env in a :class:`StepTimingVecEnv`, so that the timing
breakdown has the env's share; the callbacks timed apart as the timing callback's children)::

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
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.logger import CSVOutputFormat
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_core.zoo.checkpoint import drop_resumable_state, prune_checkpoints, save_checkpoint

if TYPE_CHECKING:
    from rich.console import Console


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


class StepTimingVecEnv(VecEnvWrapper):
    """A VecEnv wrapper that adds up the wall time spent stepping the envs it wraps (``step_async`` and
    ``step_wait``: simulation, rendering, distractions, the automatic reset at an episode's end, and every wrapper
    below it); :class:`TimingCallback` reports it as ``time/env_s``.

    ``sb3_core.zoo.experiment`` builds every env in one (the evaluation env too, so that both have the same wrapper
    chain, as SB3's ``sync_envs_normalization`` walks them side by side).

    :param venv: the env to time.
    """

    def __init__(self, venv: VecEnv):
        super().__init__(venv)
        #: Seconds spent stepping so far.
        self.seconds = 0.0

    def step_async(self, actions: np.ndarray) -> None:
        start = time.perf_counter()
        try:
            self.venv.step_async(actions)
        finally:
            self.seconds += time.perf_counter() - start

    def step_wait(self) -> VecEnvStepReturn:
        start = time.perf_counter()
        try:
            return self.venv.step_wait()
        finally:
            self.seconds += time.perf_counter() - start

    def reset(self) -> VecEnvObs:
        return self.venv.reset()


def step_timer(env: VecEnv | None) -> StepTimingVecEnv | None:
    """The :class:`StepTimingVecEnv` in ``env``'s wrapper chain, ``None`` when it has none."""
    while isinstance(env, VecEnvWrapper):
        if isinstance(env, StepTimingVecEnv):
            return env
        env = env.venv
    return None


class TimingCallback(CallbackList):
    """Log where wall time goes, cumulated since training started.

    * ``time/env_s``: stepping the env (simulation, rendering, distractions), for a training env built in a
      :class:`StepTimingVecEnv` (as ``sb3_core.zoo.train`` builds it; without one, this time is part of ``act``);
    * ``time/act_s``: the rest of data collection (policy forward, latent filtering, storing transitions);
    * ``time/callbacks_s``: inside the ``timed_callbacks`` (evaluation, checkpoints), which run during collection;
    * ``time/update_s``: ``train()`` (forward, losses, backward, optimizer steps), less the sampling where it is
      measured;
    * ``time/env_ms_per_step`` and ``time/update_ms_per_grad_step``: per-unit costs;
    * for models with CoReSAC's ``update_observers`` (per-phase timers inside ``train()``), also ``time/sample_s``
      (the replay buffer's sampling), ``time/world_model_s``, ``time/critic_s``, ``time/actor_s``. SB3's SAC and
      RADSAC report no phases: their ``train()`` is timed as a whole, sampling included in ``time/update_s``.

    Nothing is replaced on the env, the buffer or the callbacks: the env is timed by its wrapper, the update phases
    by the algorithm's own hook, and the ``timed_callbacks`` are this callback's children (as in SB3's
    ``CallbackList``, in their order), whose ``on_step`` it times.

    :param timed_callbacks: callbacks whose ``on_step`` time is reported apart from ``act``; they run as children
        of this one, so they must not also be passed to ``learn`` on their own.
    """

    def __init__(self, timed_callbacks: list[BaseCallback] | None = None, verbose: int = 0):
        super().__init__(list(timed_callbacks or []))
        self.verbose = verbose
        self.totals = {"act": 0.0, "callbacks": 0.0, "update": 0.0}
        self._env_timer: StepTimingVecEnv | None = None
        self._env_seconds_at_start = 0.0
        self._env_steps = 0
        self._updates_at_start = 0
        self._phase_start = 0.0
        self._in_train = False
        self._own_phases = False
        self._phase_seconds: dict[str, float] = {}
        self._env_at_phase = self._callbacks_at_phase = self._sample_at_phase = 0.0

    @property
    def timed_callbacks(self) -> list[BaseCallback]:
        """The callbacks whose ``on_step`` is timed (this callback's children)."""
        return self.callbacks

    # ---------------------------------------------------------------------------------------------- events
    def _on_training_start(self) -> None:
        super()._on_training_start()
        self._env_timer = step_timer(self.model.get_env())
        if self._env_timer is not None:
            # The env's steps before this callback's first learn() are not counted; a later learn() adds to them.
            self._env_seconds_at_start = self._env_timer.seconds - self.totals.get("env", 0.0)
            self.totals = {"env": self.totals.get("env", 0.0), **self.totals}
        self._updates_at_start = getattr(self.model, "_n_updates", 0)
        self._phase_start = time.perf_counter()
        # CoReSAC times its own update phases for its update observers.
        observers = getattr(self.model, "update_observers", None)
        self._own_phases = isinstance(observers, list)
        if isinstance(observers, list):
            self.totals.setdefault("sample", 0.0)
            if self._on_update not in observers:
                observers.append(self._on_update)

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self._in_train:
            # The time between the end of a rollout and the start of the next one is train().
            self._collect_phases()
            self.totals["update"] += now - self._phase_start - self._sample_in_phase
            self._in_train = False
            self._record()
        self._phase_start = now
        self._env_at_phase = self._env_seconds()
        self._callbacks_at_phase = self.totals["callbacks"]
        super()._on_rollout_start()

    def _on_step(self) -> bool:
        self._env_steps += self.training_env.num_envs
        start = time.perf_counter()
        try:
            return super()._on_step()
        finally:
            self.totals["callbacks"] += time.perf_counter() - start

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        other = self._env_seconds() - self._env_at_phase + self.totals["callbacks"] - self._callbacks_at_phase
        self.totals["act"] += now - self._phase_start - other
        self._phase_start = now
        self._in_train = True
        self._sample_at_phase = self.totals.get("sample", 0.0)
        self._record()
        super()._on_rollout_end()

    def _on_training_end(self) -> None:
        if self._own_phases and self.model is not None:
            observers = self.model.update_observers  # type: ignore[attr-defined]
            if self._on_update in observers:
                observers.remove(self._on_update)
            self._own_phases = False
        self._in_train = False
        super()._on_training_end()

    # ---------------------------------------------------------------------------------------------- helpers
    def _env_seconds(self) -> float:
        """Seconds the training env has spent stepping since training started (0 without a timer)."""
        if self._env_timer is None:
            return 0.0
        self.totals["env"] = self._env_timer.seconds - self._env_seconds_at_start
        return self.totals["env"]

    @property
    def _sample_in_phase(self) -> float:
        return self.totals.get("sample", 0.0) - self._sample_at_phase

    def _on_update(self, report: Any) -> None:
        for name, seconds in report.phase_seconds.items():
            self._phase_seconds[name] = self._phase_seconds.get(name, 0.0) + seconds

    def _collect_phases(self) -> None:
        for name, seconds in self._phase_seconds.items():
            self.totals[name] = self.totals.get(name, 0.0) + seconds
        self._phase_seconds.clear()

    def _record(self) -> None:
        self._env_seconds()
        for key, value in self.totals.items():
            self.logger.record(f"time/{key}_s", round(value, 3))
        if self._env_steps and self._env_timer is not None:
            self.logger.record("time/env_ms_per_step", round(1000 * self.totals["env"] / self._env_steps, 3))
        updates = getattr(self.model, "_n_updates", 0) - self._updates_at_start
        if updates:
            self.logger.record("time/update_ms_per_grad_step", round(1000 * self.totals["update"] / updates, 3))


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
    folder holds the whole curve even if it is stopped before its first evaluation."""

    #: Set by :func:`preload_evaluations`: the evaluations to write at training start.
    preloaded = False

    def _on_training_start(self) -> None:
        super()._on_training_start()
        if self.preloaded:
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
        finally:
            self.log_path, self.best_model_save_path = final, best_folder
        if staging is not None:
            _move_best_model(staging, best_folder)  # type: ignore[arg-type]
        if os.path.exists(temporary + ".npz"):
            _move_evaluations(temporary + ".npz", final + ".npz")
        return continue_training


def _move_best_model(staging: str, folder: str) -> None:
    if os.path.exists(os.path.join(staging, "best_model.zip")):
        os.replace(os.path.join(staging, "best_model.zip"), os.path.join(folder, "best_model.zip"))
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
    np.savez(
        temporary,
        timesteps=eval_callback.evaluations_timesteps,
        results=eval_callback.evaluations_results,
        ep_lengths=eval_callback.evaluations_length,
        **extra,
    )
    _move_evaluations(temporary + ".npz", eval_callback.log_path + ".npz")


def preload_evaluations(eval_callback: EvalCallback, npz_path: str | os.PathLike, up_to_step: int) -> int:
    """Continue a resumed run's ``evaluations.npz``: copy the earlier run's evaluations up to the checkpoint.

    :param eval_callback: the new run's callback (before training starts).
    :param npz_path: the interrupted run's ``evaluations.npz``.
    :param up_to_step: the checkpoint's step count; later evaluations (after the checkpoint) are dropped.
    :return: the number of evaluations copied.
    """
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


def estimate_remaining(
    steps_left: int, seconds_per_step: float, updates_left: int, seconds_per_update: float | None
) -> float | None:
    """Seconds left in a run that collects ``steps_left`` agent steps and runs ``updates_left`` updates.

    :param steps_left: agent steps still to collect.
    :param seconds_per_step: measured wall time per agent step, updates excluded (env, acting, callbacks).
    :param updates_left: gradient updates still to run.
    :param seconds_per_update: measured wall time per update; ``None`` before the first one was timed.
    :return: the estimate, or ``None`` while updates are expected but none has been timed.
    """
    if updates_left > 0 and seconds_per_update is None:
        return None
    return steps_left * seconds_per_step + updates_left * (seconds_per_update or 0.0)


def expected_updates(model: Any, total_timesteps: int) -> int | None:
    """The gradient updates a run up to ``total_timesteps`` agent steps will have made, or ``None`` if unknown.

    Exact up to one episode for ``gradient_steps=-1`` (CoReSAC takes ``update_ratio`` updates per collected agent
    step once ``learning_starts`` is passed; SB3's algorithms one per step); ``gradient_steps`` per ``train_freq``
    steps otherwise.
    """
    start = max(int(model.learning_starts), 0)
    steps = max(total_timesteps - start, 0)
    if model.gradient_steps < 0:
        return round(steps * float(getattr(model, "update_ratio", 1.0)))
    freq = model.train_freq
    if getattr(freq.unit, "value", freq.unit) != "step":
        return None  # per episode: depends on episode lengths
    return steps // max(int(freq.frequency), 1) * int(model.gradient_steps)


class TrainingProgressCallback(BaseCallback):
    """A progress display of agent steps and, for models that report updates (CoReSAC), of updates as well.

    SB3's progress bar counts agent steps only, so with one episode collected per phase it freezes while the
    phase's updates run (tens of seconds each on a CPU) and its time estimate leaves them out. This display
    advances on every update (through CoReSAC's ``update_observers``), and its estimate adds both remaining parts,
    each at its own measured rate: ``steps left x s/step (updates excluded) + updates left x s/update``.

    When the output is not a terminal (a log file, ``nohup``, a sweep's ``train.log``), where the bars draw nothing,
    a plain progress line is printed every ``line_interval`` seconds instead.

    :param console: where to draw (default: rich's console on stdout).
    :param line_interval: seconds between the plain progress lines written to a non-terminal output.
    """

    def __init__(self, console: Console | None = None, verbose: int = 0, line_interval: float = 120.0):
        super().__init__(verbose)
        self.console = console
        self.line_interval = line_interval
        self._last_line = -float("inf")
        self.updates_done = 0
        self.updates_total: int | None = None
        self.update_seconds = 0.0
        self._progress: Any = None
        self._steps_task: Any = None
        self._updates_task: Any = None
        self._steps_at_start = 0
        self._total_steps = 0
        self._start = 0.0
        self._phase_start: float | None = None
        self._listening = False
        self._updates_before = 0

    # ---------------------------------------------------------------------------------------------- hooks
    def _on_training_start(self) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self._start = time.perf_counter()
        self._steps_at_start = self.model.num_timesteps
        # learn() has turned total_timesteps into the absolute target (it includes the steps of a resumed run).
        self._total_steps = int(self.locals["total_timesteps"])
        self._listening = isinstance(getattr(self.model, "update_observers", None), list)
        updates_before = int(getattr(self.model, "_n_updates", 0))
        expected = expected_updates(self.model, self._total_steps) if self._listening else None
        self.updates_total = None if expected is None else max(expected - updates_before, 0)
        self._progress = Progress(
            TextColumn("{task.description:>12}"),
            BarColumn(bar_width=30),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[info]}"),
            console=self.console,
        )
        # The run's position, also when resumed (1126/12500, not 1/11375); the estimate uses this session's rates.
        self._steps_task = self._progress.add_task(
            "agent steps", total=self._total_steps, completed=self._steps_at_start, info=""
        )
        if self._listening:
            total = None if self.updates_total is None else updates_before + self.updates_total
            self._updates_task = self._progress.add_task("updates", total=total, completed=updates_before, info="")
            self._updates_before = updates_before
            self.model.update_observers.append(self._on_update)  # type: ignore[attr-defined]
        self._progress.console.print(self.compute_path())
        self._progress.start()

    def compute_path(self) -> str:
        """The line shown above the bars: device, CPU capability and threads, and the model's training precision.

        Speed differs by several times between CPU kinds (fp32 on AVX2 against bf16 on AMX), so the first lines of
        a run say which path it took.
        """
        import torch as th

        device = getattr(self.model, "device", None)
        where = f"device {device}"
        if device is None or getattr(device, "type", "cpu") == "cpu":
            where += f", CPU capability {th.backends.cpu.get_cpu_capability()}, {th.get_num_threads()} torch threads"
        reason = getattr(self.model, "precision_reason", None)
        return f"{type(self.model).__name__}: {where}" + (f"; {reason}" if reason else "")

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        # Episodic collection finishes the episode past total_timesteps: the total grows to the true count.
        self._progress.update(self._steps_task, completed=steps, total=max(self._total_steps, steps))
        self._refresh_estimate()
        return True

    def _on_rollout_end(self) -> None:
        self._phase_start = time.perf_counter()  # train() runs between the end of a rollout and the next start

    def _on_rollout_start(self) -> None:
        if self._phase_start is not None:
            self.update_seconds += time.perf_counter() - self._phase_start
            self._phase_start = None

    def _on_update(self, report: Any) -> None:
        del report  # the phase's own counts; the display shows the run's
        self.updates_done += 1
        if self._updates_task is not None:
            done_in_run = self._updates_before + self.updates_done
            total = None if self.updates_total is None else self._updates_before + self.updates_total
            self._progress.update(
                self._updates_task, completed=done_in_run, total=None if total is None else max(total, done_in_run)
            )
        self._refresh_estimate(in_phase=True)

    def _on_training_end(self) -> None:
        observers = getattr(self.model, "update_observers", None) if self._listening else None
        if observers is not None and self._on_update in observers:
            observers.remove(self._on_update)
        if self._progress is not None:
            self._on_rollout_start()
            self._refresh_estimate(force_line=True)
            self._progress.stop()
            self._progress = None
        self._listening = False

    # ---------------------------------------------------------------------------------------------- helpers
    def _print_line(self, left: float | None, force: bool) -> None:
        now = time.perf_counter()
        if not force and now - self._last_line < self.line_interval:
            return
        self._last_line = now
        updates = per_update = total = None
        if self._listening:
            updates = self._updates_before + self.updates_done
            total = None if self.updates_total is None else max(self._updates_before + self.updates_total, updates)
            per_update = self.update_seconds / self.updates_done if self.updates_done else None
        steps = self.model.num_timesteps
        print(_progress_line(steps, max(self._total_steps, steps), updates, total, per_update, left), flush=True)

    def seconds_left(self, in_phase: bool = False) -> float | None:
        """The current estimate of the seconds left (see :func:`estimate_remaining`)."""
        now = time.perf_counter()
        updating = self.update_seconds
        if in_phase and self._phase_start is not None:
            updating += now - self._phase_start
        steps_done = self.model.num_timesteps - self._steps_at_start
        if steps_done <= 0:
            return None
        per_step = max(now - self._start - updating, 0.0) / steps_done
        per_update = updating / self.updates_done if self.updates_done else None
        updates_left = max((self.updates_total or 0) - self.updates_done, 0)
        steps_left = max(self._total_steps - self.model.num_timesteps, 0)
        return estimate_remaining(steps_left, per_step, updates_left, per_update)

    def _refresh_estimate(self, in_phase: bool = False, force_line: bool = False) -> None:
        left = self.seconds_left(in_phase)
        text = "ETA -" if left is None else f"ETA {_clock(left)}"
        if self._listening:
            text += " (steps + updates)"
        self._progress.update(self._steps_task, info=text)
        if not self._progress.console.is_terminal:
            self._print_line(left, force_line)
        if self._updates_task is not None and self.updates_done:
            seconds = self.update_seconds
            if in_phase and self._phase_start is not None:
                seconds += time.perf_counter() - self._phase_start
            self._progress.update(self._updates_task, info=f"{seconds / self.updates_done:.2f} s/update")


def _progress_line(
    steps: int,
    total: int,
    updates: int | None,
    updates_total: int | None,
    seconds_per_update: float | None,
    left: float | None,
) -> str:
    """The plain progress line of :class:`TrainingProgressCallback` for a non-terminal output."""
    line = f"progress: agent steps {steps}/{total} ({100 * steps / max(total, 1):.1f}%)"
    if updates is not None:
        line += f", updates {updates}/{updates_total if updates_total is not None else '?'}"
        if seconds_per_update is not None:
            line += f" ({seconds_per_update:.2f} s/update)"
    return line + (f", ETA {_clock(left)}" if left is not None else "")


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
