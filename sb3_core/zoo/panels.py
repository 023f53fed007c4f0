"""One panel per env of a sweep's ``results.csv``: the multi-task figure, each panel with its env's floors.

    python -m sb3_core.zoo.plot benchmarks/results/cpu_six_tasks/results.csv --by-env \\
        --floors benchmarks/results/cpu_six_tasks/floors.csv -o curves.png
    python -m sb3_core.zoo.plot benchmarks/results/cpu_door/results.csv --by-env --metric success_rate \\
        --anchor "state SAC (robosuite benchmark)=benchmarks/results/cpu_door/state_sac_anchor.csv" -o success.png

Each panel holds one curve per variant (mean ± standard error across seeds, as :func:`sb3_core.zoo.curves.results_curves`
computes it), the floors of its env as dashed lines (a CSV with the columns ``env, floor, mean``, such as
``sb3_core.zoo.checks.floors`` writes; with ``--metric success_rate``, its ``success_rate`` column) and the anchor curves drawn in every panel (CSVs with ``env_steps, mean``: a
published curve to compare with, labelled with its source). ``--metric success_rate`` draws the share of evaluation
episodes that ended in success (the door's) instead of the return.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_core.zoo.curves import draw_curve, draw_references, results_curves

#: What ``--metric`` may draw: the results.csv column and the y-axis label.
METRICS = {
    "return": ("mean_return", "evaluation return (mean ± s.e.)"),
    "success_rate": ("success_rate", "success rate (mean ± s.e.)"),
}


@dataclasses.dataclass
class Anchor:
    """A published curve drawn beside the measured ones: ``label`` and its ``(env_steps, value)`` points."""

    label: str
    env_steps: np.ndarray
    values: np.ndarray


def read_floors(path: str | Path, metric: str = "return") -> dict[str, list[tuple[str, float]]]:
    """``env -> [(floor label, value), ...]`` from a floors CSV, such as ``sb3_core.zoo.checks.floors`` writes.

    :param path: the CSV (columns ``env, floor`` and ``mean``; with ``metric="success_rate"`` also ``success_rate``).
    :param metric: what the panels draw (a key of :data:`METRICS`): the floors' mean return, or their success rate
        (a floor whose env reports no success, an empty cell, is left out).
    :raises ValueError: a column is missing or a value is not a number.
    """
    column = {"return": "mean", "success_rate": "success_rate"}[metric]
    floors: dict[str, list[tuple[str, float]]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = {"env", "floor", column} - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f"{path}: not a floors file of {metric} (missing columns: {', '.join(sorted(missing))})")
        for row in reader:
            if column == "success_rate" and not row[column]:
                continue
            try:
                floors.setdefault(row["env"], []).append((row["floor"], float(row[column])))
            except ValueError:
                raise ValueError(
                    f"{path}: floor {row['floor']!r} of {row['env']}: {column} {row[column]!r} is not a number"
                ) from None
    return floors


def read_anchor(text: str) -> Anchor:
    """``LABEL=CSV`` (columns ``env_steps, mean``) as an :class:`Anchor`.

    :raises ValueError: no ``=``, an empty label, a missing column or a value that is not a number.
    """
    label, sep, path = text.partition("=")
    if not sep or not label.strip():
        raise ValueError(f"anchor {text!r}: expected LABEL=CSV, e.g. 'state SAC=anchor.csv'")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        steps = np.array([float(row["env_steps"]) for row in rows])
        values = np.array([float(row["mean"]) for row in rows])
    except OSError as e:
        raise ValueError(f"anchor {label.strip()!r}: {e}") from None
    except (KeyError, ValueError):
        raise ValueError(f"anchor {label.strip()!r}: {path} needs numeric columns env_steps and mean") from None
    return Anchor(label.strip(), steps, values)


def plot_by_env(
    rows: Sequence[dict[str, object]],
    out: str | Path,
    metric: str = "return",
    floors: dict[str, list[tuple[str, float]]] | None = None,
    anchors: Sequence[Anchor] = (),
    title: str | None = None,
) -> Path:
    """Draw one panel per env of ``rows`` (a sweep's results, :func:`sb3_core.zoo.sweep_folder.read_results`).

    :param rows: the results rows.
    :param out: the figure path (``.png``, ``.pdf``, ``.svg``).
    :param metric: a key of :data:`METRICS`.
    :param floors: per env, ``(label, value)`` dashed lines.
    :param anchors: curves drawn in every panel.
    :param title: the figure's title.
    :return: the figure's path.
    :raises ValueError: an unknown metric, or no row with a value of it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; expected one of {', '.join(METRICS)}")
    column, ylabel = METRICS[metric]
    rows = [row for row in rows if row.get(column) not in (None, "")]
    envs = sorted({str(row["env"]) for row in rows})
    if not envs:
        raise ValueError(f"no evaluation in these results has a {metric}")
    columns = min(3, len(envs))
    lines = math.ceil(len(envs) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(4.2 * columns, 3.2 * lines), dpi=120, squeeze=False)
    # One colour per variant in every panel (variant names have no spaces: the sweep refuses them).
    colours = {variant: f"C{k}" for k, variant in enumerate(sorted({str(row["variant"]) for row in rows}))}
    for ax, env in zip(axes.flat, envs):
        own = [row for row in rows if row["env"] == env]
        for curve in results_curves(own if metric == "return" else _success_as_return(own)):
            draw_curve(ax, curve, curve.legend.replace(f" {env}", ""), colours[curve.label.split(" ", 1)[0]])
        for anchor in anchors:
            ax.plot(anchor.env_steps, anchor.values, color="0.2", marker="x", linewidth=1.0, label=anchor.label)
        draw_references(ax, (floors or {}).get(env, []))
        ax.set_title(env, fontsize="small")
        ax.set_xlabel("environment steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small")
    for ax in list(axes.flat)[len(envs) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _success_as_return(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """Rows whose ``mean_return`` is the success rate, with the per-episode spread a single seed's band needs: for a
    success rate p over n episodes, the sample deviation sqrt(p (1 - p) n / (n - 1))."""
    out = []
    for row in rows:
        # A row's values are typed object (collect's text and numbers, or read_results' numbers); float() and int()
        # take both, typeshed only str or numbers.
        p, n = float(row["success_rate"]), int(row["n_episodes"])  # type: ignore[arg-type, call-overload]
        spread = math.sqrt(p * (1.0 - p) * n / (n - 1)) if n > 1 else 0.0
        out.append({**row, "mean_return": p, "std_return": spread})
    return out
