"""Learning curves from runs' ``evaluations.npz``: mean ± standard error across seeds, x in environment steps.

    python -m sb3_core.zoo.plot logs/coresac/DCS-cartpole-swingup-clean-v0_* --out cartpole.png
    python -m sb3_core.zoo.plot logs/coresac/DCS-cheetah-run-dynamic-medium-v0_* \\
        logs/sac/DCS-cheetah-run-dynamic-medium-v0_* --out cheetah.png --csv cheetah.csv

Each argument is a run folder (or its ``evaluations.npz``). Runs of the same algorithm and env ID are one curve: at
every evaluation step the curve is the mean over runs of each run's mean episode return, the band its standard error
across runs (with a single run, the standard error over that evaluation's episodes). The legend counts distinct
seeds (from each run's ``args.yml``), or runs when seeds repeat or are unknown. A folder without
``evaluations.npz`` (a run stopped before its first evaluation) is skipped with a one-line note.
The x axis converts rl_zoo3's agent steps to environment (physics) steps with the task's action repeat.
``--reference "best constant action=175.9"`` adds a dashed horizontal line per floor or target, with its label.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import math
import re
import sys
from pathlib import Path

import numpy as np

from sb3_core.zoo import protocol
from sb3_core.zoo.runs import run_settings

PROG = "sb3_core.zoo.plot"


@dataclasses.dataclass
class Run:
    """One run's evaluations, x already in environment steps."""

    folder: Path
    label: str
    env_id: str
    env_steps: np.ndarray  # (E,)
    returns: np.ndarray  # (E, episodes)
    seed: int | None = None  # from args.yml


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


def load_run(path: str | Path) -> Run:
    """Read a run folder (or its ``evaluations.npz``), its env ID and action repeat.

    :raises FileNotFoundError: no ``evaluations.npz``.
    """
    path = Path(path)
    folder = path.parent if path.suffix == ".npz" else path
    npz = folder / "evaluations.npz"
    if not npz.is_file():
        raise FileNotFoundError(f"{npz} not found (train with --eval-freq > 0)")
    data = np.load(npz)
    settings = run_settings(folder)
    # rl_zoo3 folders are {EnvName}_{k} with EnvName = the ID with "/" -> "-"; args.yml has the real ID.
    name = re.sub(r"_\d+$", "", folder.name)
    env_id = settings.get("env") or name.replace("-", "/", 1)
    algo = settings.get("algo") or folder.parent.name
    repeat = protocol.action_repeat(env_id, settings.get("env_kwargs"))
    returns = np.asarray(data["results"], dtype=float).reshape(len(data["timesteps"]), -1)
    seed = settings.get("seed")
    steps = np.asarray(data["timesteps"]) * repeat
    return Run(folder, f"{algo} {env_id}", env_id, steps, returns, None if seed is None else int(seed))


def aggregate(runs: list[Run], label: str) -> Curve:
    """Mean ± standard error across runs, on the evaluation steps every run covers.

    Runs evaluated at different steps are linearly interpolated onto the union of their steps between the latest
    first evaluation and the earliest last one: no run is extrapolated (held flat) beyond its own evaluations.
    """
    seeds = [run.seed for run in runs]
    n_seeds = None if any(seed is None for seed in seeds) else len(set(seeds))
    if len(runs) == 1:
        run = runs[0]
        n = run.returns.shape[1]
        stderr = run.returns.std(axis=1, ddof=1) / math.sqrt(n) if n > 1 else np.zeros(len(run.env_steps))
        return Curve(label, run.env_steps, run.returns.mean(axis=1), stderr, 1, n_seeds)
    start = max(run.env_steps[0] for run in runs)
    end = min(run.env_steps[-1] for run in runs)
    if start > end:
        spans = ", ".join(f"{run.folder.name}: {int(run.env_steps[0])}-{int(run.env_steps[-1])}" for run in runs)
        raise ValueError(f"{label}: the runs' evaluations do not overlap in environment steps ({spans})")
    steps = np.concatenate([run.env_steps for run in runs])
    grid = np.unique(steps[(steps >= start) & (steps <= end)])
    per_run = np.stack([np.interp(grid, run.env_steps, run.returns.mean(axis=1)) for run in runs])
    stderr = per_run.std(axis=0, ddof=1) / math.sqrt(len(runs))
    return Curve(label, grid, per_run.mean(axis=0), stderr, len(runs), n_seeds)


def parse_reference(text: str) -> tuple[str, float]:
    """``LABEL=VALUE`` (``"random actions=119.4"``) as ``(label, value)``.

    :raises ValueError: no ``=``, an empty label, or a value that is not a finite number.
    """
    label, sep, value = text.rpartition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not label.strip() or not math.isfinite(number):
        raise ValueError(f"reference {text!r}: expected LABEL=VALUE with a finite number, e.g. 'random actions=119.4'")
    return label.strip(), number


def plot(
    curves: list[Curve],
    out: str | Path,
    title: str | None = None,
    references: list[tuple[str, float]] | None = None,
) -> Path:
    """Draw the curves (line = mean, band = ± standard error) and save the figure.

    :param curves: the curves to draw.
    :param out: output path (``.png``, ``.pdf``, ``.svg``).
    :param title: figure title (default: none).
    :param references: ``(label, return)`` pairs drawn as dashed horizontal lines: floors such as random or
        constant actions, or a published figure.
    :return: the path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for curve in curves:
        # A single evaluation is a point, which a plain line would not draw.
        marker = "o" if len(curve.env_steps) == 1 else None
        (line,) = ax.plot(curve.env_steps, curve.mean, label=curve.legend, marker=marker)
        low, high = curve.mean - curve.stderr, curve.mean + curve.stderr
        ax.fill_between(curve.env_steps, low, high, color=line.get_color(), alpha=0.25)
    for (label, value), style in zip(references or [], itertools.cycle(("--", ":", "-."))):
        ax.axhline(value, color="0.4", linestyle=style, linewidth=1.0, label=f"{label} ({value:g})")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return (mean ± s.e.)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def write_csv(curves: list[Curve], path: str | Path) -> None:
    """Write the curves as CSV rows ``label,env_steps,mean,stderr,n_runs`` (reference curves to ship)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["label", "env_steps", "mean", "stderr", "n_runs"])
        for c in curves:
            for x, m, s in zip(c.env_steps, c.mean, c.stderr):
                writer.writerow([c.label, int(x), f"{m:.2f}", f"{s:.2f}", c.n_runs])


def run(argv: list[str] | None = None) -> Path:
    """Plot as the command line says; return the figure's path."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders or evaluations.npz files, or a sweep's results.csv")
    parser.add_argument("-o", "--out", default="learning_curve.png", help="figure path (.png/.pdf/.svg)")
    parser.add_argument("--labels", nargs="+", default=None, help="one label per curve, in order of appearance")
    parser.add_argument("--title", default=None)
    parser.add_argument("--csv", default=None, help="also write the aggregated curves to this CSV file")
    parser.add_argument("--reference", nargs="+", default=[], metavar="LABEL=VALUE",
                        help="dashed horizontal lines, e.g. 'random actions=119.4'")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        references = [parse_reference(text) for text in args.reference]
    except ValueError as e:
        parser.error(str(e))
    if len(args.runs) == 1 and args.runs[0].endswith(".csv"):
        # A sweep's results.csv (sb3_core.zoo.sweep): one curve per variant and env, drawn by sb3_core.zoo.sweep_results.
        from sb3_core.zoo.sweep_results import plot_results

        try:
            out = plot_results(args.runs[0], args.out, args.title, references)
        except (OSError, ValueError) as e:
            parser.error(str(e))
        print(f"wrote {out}")
        return out
    groups: dict[str, list[Run]] = {}
    for path in args.runs:
        try:
            run = load_run(path)
        except FileNotFoundError as e:
            print(f"{PROG}: skipping {path}: {e}", file=sys.stderr)
            continue
        groups.setdefault(run.label, []).append(run)
    if not groups:
        parser.error("none of the given runs has evaluations.npz (train with --eval-freq > 0)")
    if args.labels and len(args.labels) != len(groups):
        parser.error(f"--labels: {len(args.labels)} given for {len(groups)} curves ({', '.join(groups)})")
    labels = args.labels or list(groups)
    try:
        curves = [aggregate(runs, label) for label, runs in zip(labels, groups.values())]
    except ValueError as e:
        parser.error(str(e))
    out = plot(curves, args.out, args.title, references)
    if args.csv:
        write_csv(curves, args.csv)
    for c in curves:
        last = f"{c.mean[-1]:.1f} ± {c.stderr[-1]:.1f}"
        print(f"{c.legend}: last at {int(c.env_steps[-1])} env steps: {last}")
    print(f"wrote {out}")
    return out


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-plot``)."""
    run(argv)


if __name__ == "__main__":
    main()
