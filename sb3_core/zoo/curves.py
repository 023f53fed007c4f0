"""A learning curve, mean ± standard error across seeds, the curves of a sweep's ``results.csv`` and how one is
drawn on an axes: what :mod:`sb3_core.zoo.plot` (one axes) and :mod:`sb3_core.zoo.panels` (one per env) share.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_core.zoo.seed_statistics import mean_stderr, stderr_from_std
from sb3_core.zoo.sweep_folder import is_finished


@dataclasses.dataclass
class Curve:
    """Mean ± standard error across the runs of one label."""

    label: str
    env_steps: np.ndarray
    mean: np.ndarray
    stderr: np.ndarray
    n_runs: int
    n_seeds: int | None = None  # distinct seeds, None when any run's seed is unknown

    @property
    def legend(self) -> str:
        """``label (k seeds)`` when every run has its own seed, ``label (n runs, k seeds)`` otherwise."""
        plural = "s" * (self.n_runs > 1)
        if self.n_seeds == self.n_runs:
            return f"{self.label} ({self.n_runs} seed{plural})"
        if self.n_seeds is None:
            return f"{self.label} ({self.n_runs} run{plural})"
        return f"{self.label} ({self.n_runs} run{plural}, {self.n_seeds} seed{'s' * (self.n_seeds > 1)})"


def results_curves(rows: Sequence[dict[str, object]]) -> list[Curve]:
    """Learning curves of a sweep's ``results.csv`` rows per (variant, env): mean ± standard error across seeds at
    the steps every seed reached.

    With one seed the band is the standard error over that evaluation's episodes (as a single run is drawn). Where
    some seeds of a (variant, env) finished and others are still running, the running ones are drawn as their own
    curve, labelled ``(in progress)``: averaged in, they would cut the finished seeds' curve to the steps a running
    seed has reached.
    """
    has_finished = {(str(row["variant"]), str(row["env"])) for row in rows if is_finished(row)}
    groups: dict[tuple[str, str], dict[int, dict[int, dict[str, object]]]] = {}
    for row in rows:
        variant, env = str(row["variant"]), str(row["env"])
        running = (variant, env) in has_finished and not is_finished(row)
        key = (variant, f"{env} (in progress)" if running else env)
        # A row's values are typed object (collect's text and numbers, or read_results' numbers); int() and float()
        # take both, typeshed only str or numbers: hence the ignores of this function.
        by_step = groups.setdefault(key, {}).setdefault(int(row["seed"]), {})  # type: ignore[call-overload]
        by_step[int(row["env_steps"])] = row  # type: ignore[call-overload]
    out = []
    for (variant, env), by_seed in groups.items():
        steps = sorted(set.intersection(*(set(r) for r in by_seed.values())))
        if not steps:
            continue
        means = np.array(
            [[float(by_seed[s][x]["mean_return"]) for x in steps] for s in by_seed]  # type: ignore[arg-type]
        )
        if len(by_seed) == 1:
            (seed,) = by_seed
            n_episodes = np.array([int(by_seed[seed][x]["n_episodes"]) for x in steps])  # type: ignore[call-overload]
            std = np.array([float(by_seed[seed][x]["std_return"]) for x in steps])  # type: ignore[arg-type]
            stderr = np.asarray(stderr_from_std(std, n_episodes))  # an array, for arrays
        else:
            stderr = mean_stderr(means, axis=0)[1]
        n = len(by_seed)
        out.append(Curve(f"{variant} {env}", np.array(steps), means.mean(axis=0), stderr, n, n_seeds=n))
    return out


def draw_curve(ax: Any, curve: Curve, label: str | None = None, color: str | None = None) -> None:
    """One curve on ``ax``: the mean as a line (a point for a single evaluation), ± standard error as a band."""
    # A single evaluation is a point, which a plain line would not draw.
    marker = "o" if len(curve.env_steps) == 1 else None
    (line,) = ax.plot(curve.env_steps, curve.mean, label=label or curve.legend, marker=marker, color=color)
    ax.fill_between(
        curve.env_steps, curve.mean - curve.stderr, curve.mean + curve.stderr, color=line.get_color(), alpha=0.25
    )


def draw_references(ax: Any, references: Sequence[tuple[str, float]]) -> None:
    """``(label, value)`` pairs as labelled dashed horizontal lines (floors, published figures) on ``ax``."""
    for (label, value), style in zip(references, itertools.cycle(("--", ":", "-."))):
        ax.axhline(value, color="0.4", linestyle=style, linewidth=1.0, label=f"{label} ({value:g})")
