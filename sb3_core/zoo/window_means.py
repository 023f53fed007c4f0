"""Each cell's mean return over windows of environment steps: where a long run's curve is still rising.

A single evaluation (5 episodes) moves by tens of return points from one to the next, so the summary's point values
at 250K or 500K say little about whether a run has flattened. The mean of, say, the ten evaluations in each 100K
environment steps does::

    python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_paper_budget_runs --window-steps 100000

writes ``windows.csv`` (``algo, variant, env, seed, finished, window_start, window_end, n_evals, mean``, one row per
cell and window) and ``windows.md`` (a row per cell, a column per window) beside ``results.csv``. A window holds the
evaluations at environment steps ``window_start < step <= window_end``; an evaluation at step 0 (before training)
falls in none.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_core.zoo.sweep_folder import is_finished, steps_label

WINDOWS_CSV, WINDOWS_MD = "windows.csv", "windows.md"


@dataclasses.dataclass(frozen=True)
class WindowMean:
    """The mean of one cell's evaluation returns at environment steps in ``(window_start, window_end]``."""

    algo: str
    variant: str
    env: str
    seed: int
    finished: bool
    window_start: int
    window_end: int
    n_evals: int
    mean: float


#: Columns of ``windows.csv``: :class:`WindowMean`'s fields.
WINDOW_COLUMNS = tuple(field.name for field in dataclasses.fields(WindowMean))


def window_means(rows: Sequence[dict[str, object]], width: int) -> list[WindowMean]:
    """Per cell (variant, env, seed), the mean of its evaluations' mean returns in each window of ``width``
    environment steps that holds at least one.

    :param rows: :func:`sb3_core.zoo.sweep_results.collect`'s rows (or ``results.csv`` read back).
    :param width: the window's width in environment steps (e.g. 100000).
    :return: rows sorted by variant, env, seed and window.
    :raises ValueError: ``width`` is not a positive number of steps.
    """
    if width <= 0:
        raise ValueError(
            f"--window-steps must be a positive number of environment steps (the window width), got {width}"
        )
    cells: dict[tuple[str, str, int, str], dict[int, list[float]]] = {}
    finished: dict[tuple[str, str, int, str], bool] = {}
    for row in rows:
        # A row's values are typed object (collect's text and numbers, or read_results' numbers); int() and float()
        # take both, typeshed only str or numbers.
        step = int(row["env_steps"])  # type: ignore[call-overload]
        if step <= 0:
            continue
        key = (str(row["variant"]), str(row["env"]), int(row["seed"]), str(row["algo"]))  # type: ignore[call-overload]
        window_returns = cells.setdefault(key, {}).setdefault((step - 1) // width, [])
        window_returns.append(float(row["mean_return"]))  # type: ignore[arg-type]
        finished[key] = is_finished(row)
    means = []
    for key in sorted(cells):
        variant, env, seed, algo = key
        for index, returns in sorted(cells[key].items()):
            means.append(
                WindowMean(
                    algo,
                    variant,
                    env,
                    seed,
                    finished[key],
                    index * width,
                    (index + 1) * width,
                    len(returns),
                    float(np.mean(returns)),
                )
            )
    return means


def windows_markdown(means: Sequence[WindowMean]) -> str:
    """The window means as a Markdown table: a row per cell, a column per window.

    A window in which a cell has fewer evaluations than the fullest cell has there (a running cell's last one) says
    how many it holds, so a partial mean is not read as a whole one.
    """
    windows = sorted({(m.window_start, m.window_end) for m in means})
    fullest = {window: max(m.n_evals for m in means if (m.window_start, m.window_end) == window) for window in windows}
    by_cell: dict[tuple[str, str, str, int, bool], dict[tuple[int, int], WindowMean]] = {}
    for m in means:
        by_cell.setdefault((m.variant, m.algo, m.env, m.seed, m.finished), {})[(m.window_start, m.window_end)] = m
    header = "| variant | algo | env | seed |" + "".join(f" {steps_label(a)}–{steps_label(b)} |" for a, b in windows)
    lines = [header, "|" + "---|" * (4 + len(windows))]
    for (variant, algo, env, seed, finished), cell in by_cell.items():
        values = []
        for window in windows:
            found = cell.get(window)
            if found is None:
                values.append("–")
            elif found.n_evals < fullest[window]:
                values.append(f"{found.mean:.1f} ({found.n_evals} of {fullest[window]} evals)")
            else:
                values.append(f"{found.mean:.1f}")
        status = "" if finished else " (unfinished)"
        lines.append(f"| {variant} | {algo} | `{env}` | {seed}{status} | " + " | ".join(values) + " |")
    if not by_cell:
        lines.append("\nNo run has an evaluation yet.")
    else:
        lines.append(
            "\nEach column: the mean of a cell's evaluation returns after its first step, up to and including its last."
        )
    return "\n".join(lines) + "\n"


def write_windows(folder: Path, means: Sequence[WindowMean]) -> list[Path]:
    """Write ``windows.csv`` and ``windows.md`` into a sweep folder.

    :param folder: the sweep folder.
    :param means: :func:`window_means` of its results rows.
    :return: the paths written.
    """
    windows_csv = folder / WINDOWS_CSV
    with open(windows_csv, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(WINDOW_COLUMNS)
        for m in means:
            writer.writerow([*dataclasses.astuple(m)[:-1], f"{m.mean:.3f}"])  # mean, the last field, to 3 places
    windows_md = folder / WINDOWS_MD
    windows_md.write_text(windows_markdown(means))
    return [windows_csv, windows_md]
