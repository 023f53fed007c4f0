"""A sweep folder on disk: its cells, where each stands, its attempts and its ``results.csv`` rows.

What ``sb3_core.zoo.sweep`` (runs the cells), ``sb3_core.zoo.sweep_results`` (writes the results files) and
``sb3_core.zoo.plot`` (draws them) share, so the three import this module and not each other:
``sweep`` → ``sweep_results`` → ``plot`` → ``sweep_folder``.

A cell's run folders are ``{folder}/{variant}/{EnvName}/seed{S}/{algo}/{EnvName}_{k}``; the cell folder
(``.../seed{S}``) also holds :data:`ATTEMPTS_FILE` and :data:`LOG_FILE`. ``results.csv`` stores each row's
``run_dir`` relative to the sweep folder, so a copied results folder names its runs on any machine.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sb3_core.zoo.runs import (
    EVALUATIONS_FILE,
    PROGRESS_FILE,
    env_name,
    final_model,
    model_step,
    read_evaluations,
    run_folders,
    saved_step,
    target_timesteps,
)

#: Per-cell files in the cell folder: one JSON line per attempt, and the attempts' training output.
ATTEMPTS_FILE, LOG_FILE = "sweep_attempts.jsonl", "train.log"


def add_summary_steps_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--summary-steps``, the summary table's environment steps (``sweep`` and ``sweep_results`` both take it).

    :param parser: the command line parser to extend
    """
    parser.add_argument(
        "--summary-steps",
        nargs="+",
        type=int,
        default=None,
        help="environment steps of the summary table (default: each row's last common step)",
    )


#: Columns of ``results.csv``.
RESULT_COLUMNS = (
    "algo",
    "variant",
    "env",
    "seed",
    "env_steps",
    "agent_steps",
    "mean_return",
    "std_return",
    "n_episodes",
    "finished",
    "run_dir",
)
#: Columns a ``results.csv`` may have after :data:`RESULT_COLUMNS`: the share of an evaluation's episodes that ended
#: in success (the door's ``is_success``), blank for envs that report none and in files written before it.
OPTIONAL_RESULT_COLUMNS = ("success_rate",)
RESULTS_FILE, CELLS_FILE = "results.csv", "cells.csv"
#: Sub-folder of a sweep folder holding the results of cells run elsewhere: a copy of a results folder written by
#: ``sb3_core.zoo.sweep_results`` (its ``results.csv`` and ``cells.csv``). Its finished cells are skipped by the
#: sweep and kept in the results. Only this explicit copy counts, never the sweep's own last ``results.csv``: a run
#: folder moved or deleted here must not come back as finished.
RECORDED_DIR = "recorded"


@dataclasses.dataclass(frozen=True)
class Variant:
    """One row of the grid: an algorithm with its config and extra hyperparameters, under its own folder name.

    :param name: the folder name (``coresac``, ``coresac-joint``, ...).
    :param algo: the ``--algo`` of ``sb3_core.zoo.train``.
    :param conf: the ``-conf`` value (a packaged name or a path); ``None`` for the training entry point's default.
    :param params: extra hyperparameters, passed as ``-params key:value`` (values are Python objects).
    :param envs: the env IDs of this variant; ``None`` for all of the grid's.
    :param seeds: the seeds of this variant; ``None`` for the grid's.
    """

    name: str
    algo: str
    conf: str | None = None
    params: tuple[tuple[str, Any], ...] = ()
    envs: tuple[str, ...] | None = None
    seeds: tuple[int, ...] | None = None

    def __hash__(self) -> int:
        # A grid's params may hold lists and mappings (``train_freq: [4, step]``), which do not hash: their repr
        # (what -params writes) does, and equal variants write the same.
        return hash((self.name, self.algo, self.conf, repr(self.params), self.envs, self.seeds))


@dataclasses.dataclass(frozen=True)
class Cell:
    """One training run of the grid.

    :param variant: the variant it belongs to.
    :param env_id: the env ID.
    :param seed: the ``--seed``.
    :param folder: the sweep folder (absolute).
    """

    variant: Variant
    env_id: str
    seed: int
    folder: Path

    @property
    def log_folder(self) -> Path:
        """The ``-f`` of the cell's training runs: ``{folder}/{variant}/{EnvName}/seed{S}``."""
        return self.folder / self.variant.name / env_name(self.env_id) / f"seed{self.seed}"

    @property
    def label(self) -> str:
        """``{variant} {env ID} seed {S}``, as the sweep's messages name the cell."""
        return f"{self.variant.name} {self.env_id} seed {self.seed}"

    def run_folders(self) -> list[Path]:
        """The cell's run folders, oldest first (each resume adds one)."""
        return run_folders(self.log_folder / self.variant.algo, self.env_id)


@dataclasses.dataclass(frozen=True)
class CellState:
    """Where a cell stands on disk.

    :param finished: the run folder whose final model reached the run's ``n_timesteps``, if any; for a cell known
        only from the sweep's ``recorded/results.csv``, the run folder recorded there (perhaps on another machine).
    :param resume_from: otherwise, the run folder holding the newest checkpoint, if any.
    :param steps: agent steps of that final model or checkpoint (0 for a cell with neither).
    """

    finished: Path | None
    resume_from: Path | None
    steps: int


# ---------------------------------------------------------------------------------------------------- cell state
def latest_step(run: Path) -> int:
    """The newest agent step a run folder records: its last ``progress.csv`` row or the state a resume would start
    from (0 when it records neither)."""
    from sb3_core.zoo.checkpoint import newest_state

    rows = progress_rows(run)
    steps = [int(float(rows[-1]["time/total_timesteps"]))] if rows else []
    state = newest_state(run)
    if state is not None:
        steps.append(model_step(state) or 0)
    return max(steps, default=0)


def progress_rows(run: Path) -> list[dict[str, str]]:
    """A run folder's ``progress.csv`` rows that record a step, oldest first (none when the file is missing)."""
    path = run / PROGRESS_FILE
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        # SB3 rewrites the header when a key first appears: rows keep the columns of the header before them.
        return [row for row in csv.DictReader(f) if row.get("time/total_timesteps")]


def cell_state(cell: Cell) -> CellState:
    """Finished, resumable from a checkpoint, or not started (see :class:`CellState`)."""
    from sb3_core.zoo.checkpoint import newest_complete_state

    best: tuple[int, int, Path] | None = None
    for k, run in enumerate(cell.run_folders()):
        final = final_model(run, cell.env_id)
        steps, target = saved_step(final) if final.is_file() else None, target_timesteps(run)
        if steps is not None and target is not None and steps >= target:
            return CellState(run, None, steps)
        # What train -i resumes this folder from, when complete: a grid's cell resumes with its buffer, or starts anew.
        state = newest_complete_state(run, cell.env_id)
        if state is not None:
            candidate = (model_step(state) or 0, k, run)
            best = candidate if best is None or candidate[:2] > best[:2] else best
    recorded = recorded_finished_cells(cell.folder).get((cell.variant.name, cell.env_id, cell.seed))
    if recorded:  # finished elsewhere (its run folder is not here): the recorded result stands
        return CellState(Path(str(recorded[-1]["run_dir"])), None, max(row_int(r, "agent_steps") for r in recorded))
    return CellState(None, best[2], best[0]) if best else CellState(None, None, 0)


def attempts(cell: Cell) -> list[dict[str, Any]]:
    """The attempt records of a cell (one per started attempt, plus one per attempt that ended)."""
    path = cell.log_folder / ATTEMPTS_FILE
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []


# ---------------------------------------------------------------------------------------------------- progress
@dataclasses.dataclass(frozen=True)
class CellProgress:
    """How far a cell has come and what the rest will cost, from its files (nothing is loaded).

    :param steps: the newest agent step any of its run folders records (``progress.csv``, checkpoint, final model).
    :param target: the ``n_timesteps`` it trains to (``None``: not recorded yet).
    :param last_eval: ``(agent step, mean return)`` of its newest evaluation, or ``None``.
    :param rate: measured agent steps per second (``None``: nothing measured yet).
    """

    steps: int
    target: int | None
    last_eval: tuple[int, float] | None
    rate: float | None

    @property
    def seconds_left(self) -> float | None:
        """Estimated seconds to the target at the measured rate (``None`` when either is unknown)."""
        if self.target is None or not self.rate:
            return None
        return max(self.target - self.steps, 0) / self.rate

    def describe(self) -> str:
        """One line: ``step 1200/62500 (1.9%), last evaluation at step 1000: 123.4, 2.50 steps/s, about 6h 49m
        left`` (steps are agent steps; what is not known yet is said so)."""
        parts = [
            f"step {self.steps}/{self.target} ({100 * self.steps / self.target:.1f}%)"
            if self.target
            else f"step {self.steps} (target not recorded yet)"
        ]
        if self.last_eval is None:
            parts.append("no evaluation yet")
        else:
            parts.append(f"last evaluation at step {self.last_eval[0]}: {self.last_eval[1]:.1f}")
        if self.rate is None:
            if not (self.target and self.steps >= self.target):  # a finished cell needs no rate
                parts.append("no measured rate yet")
        else:
            left = self.seconds_left
            parts.append(f"{self.rate:.2f} steps/s" + (f", about {_duration(left)} left" if left else ""))
        return ", ".join(parts)


def _duration(seconds: float) -> str:
    minutes = math.ceil(seconds / 60)
    if minutes < 60:
        return f"{minutes}m"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h {minutes:02d}m" if hours < 48 else f"{hours // 24}d {hours % 24}h"


#: How many of the newest ``progress.csv`` intervals the measured rate is the median of.
RATE_INTERVALS = 10


def _recent_rate(rows: list[dict[str, str]]) -> float | None:
    """The median steps per second over the newest :data:`RATE_INTERVALS` intervals between rows that record both the
    step and the elapsed seconds, from the first row with a ``train/`` value on (all rows if none has one yet).

    The median, not the last interval alone, so that one slow stretch (another job sharing the core for a few
    minutes) does not make the estimate of the time left swing; the warm-up rows are left out because their steps,
    taken before any gradient step, are many times faster than the rest.
    """
    import numpy as np

    # Rows before the first one with a train/ value were logged in the warm-up, before any gradient step.
    updating = next((k for k, r in enumerate(rows) if any(v for key, v in r.items() if key.startswith("train/"))), 0)
    timed = [
        (float(r["time/total_timesteps"]), float(r["time/time_elapsed"]))
        for r in rows[updating:]
        if r.get("time/total_timesteps") and r.get("time/time_elapsed")
    ]
    newest = timed[-RATE_INTERVALS - 1 :]
    rates = [
        (steps_b - steps_a) / (time_b - time_a)
        for (steps_a, time_a), (steps_b, time_b) in zip(newest, newest[1:])
        if time_b > time_a and steps_b > steps_a
    ]
    return float(np.median(rates)) if rates else None


def cell_progress(cell: Cell) -> CellProgress:
    """The step reached, newest evaluation and measured rate of a cell (see :class:`CellProgress`).

    The rate is the median over the newest run folder's last ``progress.csv`` intervals (see :func:`_recent_rate`:
    neither the fast warm-up steps before the first update nor one slow stretch count), else its last row's
    ``time/fps`` (steps since that attempt started over its seconds); without either, the steps per second of the
    cell's attempts that ended. A cell finished elsewhere (:func:`recorded_finished_cells`) reports its recorded steps
    and last return.
    """
    import numpy as np

    steps, target, last_eval, rate = 0, None, None, None
    for run in cell.run_folders():
        target = target_timesteps(run) or target
        steps = max(steps, latest_step(run))
        rows = progress_rows(run)
        recent = _recent_rate(rows)
        if recent is not None:
            rate = recent
        elif rows and rows[-1].get("time/fps"):
            rate = float(rows[-1]["time/fps"]) or rate
        data = read_evaluations(run / EVALUATIONS_FILE)  # None: missing, or cut short by a kill
        if data is not None:
            if len(data["timesteps"]):
                last_eval = (int(data["timesteps"][-1]), float(np.mean(data["results"][-1])))
    # Finished elsewhere (its run folder is not here): its recorded rows stand. Read only when no evaluation is here.
    recorded = (
        recorded_finished_cells(cell.folder).get((cell.variant.name, cell.env_id, cell.seed))
        if last_eval is None
        else None
    )
    if recorded:
        newest = max(recorded, key=lambda row: int(row["agent_steps"]))  # type: ignore[call-overload]
        last_eval = (int(newest["agent_steps"]), float(newest["mean_return"]))  # type: ignore[call-overload,arg-type]
        steps, target = max(steps, last_eval[0]), target or last_eval[0]
    if rate is None:
        records = attempts(cell)
        starts = [r for r in records if "argv" in r]
        ends = [r for r in records if "status" in r]
        # Ended attempts follow their starts in order (one process at a time per cell).
        done = sum(
            max(int(end.get("steps", 0)) - int(start.get("resume_step") or 0), 0) for start, end in zip(starts, ends)
        )
        wall = sum(float(end.get("wall_s", 0.0)) for end in ends)
        rate = done / wall if done and wall > 0 else None
    return CellProgress(steps, target, last_eval, rate)


# ---------------------------------------------------------------------------------------------------- results rows
def relative_run_dir(run: str | Path, folder: str | Path) -> str:
    """A run folder as ``results.csv`` stores it: relative to the sweep folder when inside it, else as given
    (a recorded run of another machine, written before ``run_dir`` was relative)."""
    run, root = Path(run), Path(folder).resolve()
    try:
        return (run if run.is_absolute() else run.resolve()).relative_to(root).as_posix()
    except ValueError:
        return str(run)


def read_results(path: str | Path, folder: str | Path | None = None) -> list[dict[str, object]]:
    """Read a ``results.csv`` back (numbers as numbers, ``run_dir`` as an absolute path).

    :param path: the ``results.csv``.
    :param folder: the sweep folder its relative ``run_dir`` values are relative to (default: the file's folder);
        absolute values (files written before they were stored relative) are kept as they are.
    :raises ValueError: the file lacks a column of :data:`RESULT_COLUMNS` (not a sweep's results file).
    """
    base = Path(path).parent if folder is None else Path(folder)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = set(RESULT_COLUMNS) - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f"{path} is not a sweep results file (missing columns: {', '.join(sorted(missing))})")
        rows: list[dict[str, object]] = []
        for row in reader:
            run_dir = Path(row["run_dir"])
            rows.append(
                {
                    **row,
                    "seed": int(row["seed"]),
                    "env_steps": int(row["env_steps"]),
                    "agent_steps": int(row["agent_steps"]),
                    "mean_return": float(row["mean_return"]),
                    "std_return": float(row["std_return"]),
                    "n_episodes": int(row["n_episodes"]),
                    "success_rate": float(row["success_rate"]) if row.get("success_rate") else None,
                    "run_dir": str(run_dir if run_dir.is_absolute() else (base / run_dir).resolve()),
                }
            )
    return rows


def steps_label(steps: int) -> str:
    """A step count as tables head it: ``100000`` as ``100K``, ``1250`` as it is."""
    return f"{steps // 1000}K" if steps % 1000 == 0 and steps >= 1000 else str(steps)


def seeds_mean_label(mean: float, stderr: float, n_seeds: int) -> str:
    """A mean over seeds as the tables write it: ``323.4 ± 83.0 (2 seeds)``, or ``240.4 (1 seed)`` where the
    standard error is NaN (a single seed)."""
    return f"{mean:.1f} (1 seed)" if math.isnan(stderr) else f"{mean:.1f} ± {stderr:.1f} ({n_seeds} seeds)"


def row_int(row: Mapping[str, object], key: str) -> int:
    """A whole-number column of a results row: an int from collecting, a number or its text read back."""
    value = row[key]
    if not isinstance(value, (int, float, str)):
        raise TypeError(f"column {key!r} of a results row is not a number: {value!r}")
    return int(value)


def row_float(row: Mapping[str, object], key: str) -> float:
    """A numeric column of a results row (a float from collecting, a number or its text read back)."""
    value = row[key]
    if not isinstance(value, (int, float, str)):
        raise TypeError(f"column {key!r} of a results row is not a number: {value!r}")
    return float(value)


def is_finished(row: dict[str, object]) -> bool:
    """Whether a results row belongs to a finished cell (a bool from collecting, a string read back)."""
    return row["finished"] in (True, "True")


def finished_cells(
    path: str | Path, folder: str | Path | None = None
) -> dict[tuple[str, str, int], list[dict[str, object]]]:
    """The rows of each finished cell of a ``results.csv`` (as :func:`read_results` gives them, oldest
    evaluation first), keyed by (variant, env, seed).

    :param path: the ``results.csv``.
    :param folder: the sweep folder its ``run_dir`` values are relative to (default: the file's folder).
    """
    cells: dict[tuple[str, str, int], list[dict[str, object]]] = {}
    for row in read_results(path, folder):
        if is_finished(row):
            cells.setdefault((str(row["variant"]), str(row["env"]), row_int(row, "seed")), []).append(row)
    return cells


def recorded_finished_cells(folder: str | Path) -> dict[tuple[str, str, int], list[dict[str, object]]]:
    """:func:`finished_cells` of a sweep folder's :data:`RECORDED_DIR` ``results.csv`` (its run folders relative to
    this sweep folder, as on the machine that ran them); empty without that file."""
    path = Path(folder) / RECORDED_DIR / RESULTS_FILE
    return finished_cells(path, folder) if path.is_file() else {}
