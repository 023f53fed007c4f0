"""A progress display of agent steps and updates, with a time estimate that counts both (``-P``).

SB3's progress bar counts agent steps only, so it freezes while a training phase's updates run;
:class:`TrainingProgressCallback` also advances on every update (through CoReSAC's ``update_observers``) and prints
plain progress lines where the output is not a terminal.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from stable_baselines3.common.callbacks import BaseCallback

if TYPE_CHECKING:
    from rich.console import Console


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
        # One line however narrow the console: rich would wrap it, and a log file would show it as two.
        self._progress.console.print(self.compute_path(), soft_wrap=True, markup=False, highlight=False)
        self._progress.start()

    def compute_path(self) -> str:
        """The line shown above the bars: device, CPU capability and threads, and the model's training precision.

        Speed differs by several times between CPU kinds (fp32 on AVX2 against bf16 on AMX), so the first lines of
        a run say which path it took. A model that printed why it trains in its precision (CoReSAC at
        ``verbose >= 1``, as ``sb3_core.zoo.train`` makes it) is not repeated: the line names the precision only.
        """
        import torch as th

        device = getattr(self.model, "device", None)
        where = f"device {device}"
        if device is None or getattr(device, "type", "cpu") == "cpu":
            threads = th.get_num_threads()
            capability = th.backends.cpu.get_cpu_capability()
            where += f", CPU capability {capability}, {threads} torch thread{'s' * (threads != 1)}"
        reason = getattr(self.model, "precision_reason", None)
        if reason and self.model.verbose >= 1:  # the model printed the reason when it was built
            precision = str(getattr(self.model, "encoder_precision", ""))
            where += f", encoder {_PRECISION_NAMES.get(precision, precision)}"
        elif reason:
            where += f"; {reason}"
        return f"{type(self.model).__name__}: {where}"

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


#: ``encoder_precision`` as the start-up line names it.
_PRECISION_NAMES = {"no": "fp32", "bf16": "bf16"}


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
