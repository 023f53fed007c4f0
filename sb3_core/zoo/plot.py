"""Learning curves from runs' ``evaluations.npz``: mean ± standard error across seeds, x in environment steps.

    python -m sb3_core.zoo.plot logs/coresac/DCS-cartpole-swingup-clean-v0_* --out cartpole.png
    python -m sb3_core.zoo.plot logs/coresac/DCS-cheetah-run-dynamic-medium-v0_* \\
        logs/sac/DCS-cheetah-run-dynamic-medium-v0_* --out cheetah.png --csv cheetah.csv

Each argument is a run folder (or its ``evaluations.npz``). Runs of the same algorithm and env ID are one curve: at
every evaluation step the curve is the mean over runs of each run's mean episode return, the band its standard error
across runs (with a single run, the standard error over that evaluation's episodes). The legend counts distinct
seeds (from each run's ``args.yml``), or runs when seeds repeat or are unknown. The parts of one resumed run (a
folder made by ``train -i`` and the folder it continued) are one run: joined into one curve, the older part up to the
step it was resumed from. A folder without ``evaluations.npz`` (a run stopped before its first evaluation) is skipped
with a one-line note that says when its first evaluation is due.
The x axis converts rl_zoo3's agent steps to environment (physics) steps with the task's action repeat.
``--reference "best constant action=175.9"`` adds a dashed horizontal line per floor or target, with its label.
A sweep's ``results.csv`` with ``--by-env`` is drawn one panel per env, with per-env ``--floors`` and published
``--anchor`` curves, its return or (``--metric success_rate``) success rate: :mod:`sb3_core.zoo.panels`.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from sb3_core.zoo import protocol
from sb3_core.zoo.cli import fail
from sb3_core.zoo.curves import Curve, draw_curve, draw_references, results_curves
from sb3_core.zoo.runs import EVALUATIONS_FILE, model_step, read_evaluations, run_env_name, run_number, run_settings
from sb3_core.zoo.seed_statistics import mean_stderr
from sb3_core.zoo.sweep_folder import latest_step, read_results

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
    trained_agent: str | None = None  # args.yml's -i ("" for a fresh start; None: not recorded)
    resume_step: int | None = None  # environment steps of the model it was resumed from, when known
    continues: Path | None = None  # args.yml's continues_run, resolved: the folder this one continues


def load_run(path: str | Path) -> Run:
    """Read a run folder (or its ``evaluations.npz``), its env ID and action repeat.

    :raises FileNotFoundError: no ``evaluations.npz`` (the message says when the next evaluation is due).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(_no_such_run(path))
    folder = path.parent if path.suffix == ".npz" else path
    npz = folder / EVALUATIONS_FILE
    settings = run_settings(folder)
    if not npz.is_file():
        raise FileNotFoundError(_no_evaluation(folder, settings))
    data = read_evaluations(npz)
    if data is None:
        raise FileNotFoundError(
            f"{npz} cannot be read (cut off mid-write by a kill?); its run's newer folders hold the whole curve"
        )
    # EnvName is the ID with "/" -> "-"; args.yml has the real ID.
    env_id = settings.get("env") or run_env_name(folder).replace("-", "/", 1)
    algo = settings.get("algo") or folder.parent.name
    repeat = protocol.action_repeat(env_id, settings.get("env_kwargs"))
    returns = np.asarray(data["results"], dtype=float).reshape(len(data["timesteps"]), -1)
    seed = settings.get("seed")
    steps = np.asarray(data["timesteps"]) * repeat
    trained_agent = settings.get("trained_agent")
    continues = settings.get("continues_run")  # written by sb3_core.zoo.train since it keeps a resumed run's seed
    resumed = settings.get("resume_step")
    if resumed is None and trained_agent:
        resumed = model_step(str(trained_agent))  # a checkpoint's name, or a final model's data
    return Run(
        folder,
        f"{algo} {env_id}",
        env_id,
        steps,
        returns,
        None if seed is None else int(seed),
        None if trained_agent is None else str(trained_agent),
        None if resumed is None else int(resumed) * repeat,
        None if not continues else (folder / str(continues)).resolve(),
    )


def _no_such_run(path: Path) -> str:
    """Why ``path`` names no run: it does not exist (a shell pattern that matched nothing arrives as typed)."""
    typed = any(c in str(path) for c in "*?[")
    return "no such run folder or evaluations.npz" + (" (no folder matches this pattern)" if typed else "")


def _no_evaluation(folder: Path, settings: dict) -> str:
    """Why a run has no ``evaluations.npz``: not evaluated yet (and when it will be), or never evaluating."""
    eval_freq = settings.get("eval_freq")
    if eval_freq is None or int(eval_freq) <= 0:
        return f"{folder / EVALUATIONS_FILE} not found: the run does not evaluate (train with --eval-freq > 0)"
    every = int(eval_freq)
    # A continuation starts at the step it resumed at, though its own logs may record none yet.
    resumed = int(settings.get("resume_step") or 0)
    step = max(latest_step(folder), resumed)
    at = f"at agent step {step}" if step else "before its first logged step"
    due = (step // every + 1) * every if step >= every else every
    return (
        f"no evaluation has happened yet: the run is {at} and evaluates every {every} agent steps "
        f"(eval_freq), so its {'next' if resumed else 'first'} evaluation is due at agent step {due}"
    )


def _continued_folder(run: Run, candidates: list[Run]) -> Run | None:
    """The run among ``candidates`` that ``run`` was resumed from (its ``args.yml`` ``continues_run``, else the
    ``trained_agent`` that rl_zoo3 records), if any."""
    if run.continues is not None:
        return next((other for other in candidates if other.folder.resolve() == run.continues), None)
    if not run.trained_agent:
        return None
    target = Path(run.trained_agent)
    target = target.parent if target.suffix == ".zip" else target
    resolved = target.resolve()
    for other in candidates:
        if other is run:
            continue
        folder = other.folder.resolve()
        # A relative -i was relative to the directory train ran in, which may not be this one: match its tail.
        if folder == resolved or (not target.is_absolute() and folder.parts[-len(target.parts) :] == target.parts):
            return other
    return None


def join_parts(runs: list[Run]) -> list[Run]:
    """Join the parts of each resumed run (one folder per ``train -i``) into one :class:`Run`.

    A part continues another when its ``args.yml`` names that folder (``continues_run``, or the ``-i`` that rl_zoo3
    records as ``trained_agent`` in every run); for folders without that record, when both have the same seed and
    the later part's evaluations all come after the earlier part's. The joined run has the first part's folder and
    seed (a resumed run once drew a fresh seed), the earlier part's evaluations up to the step it was resumed from
    (before the later part's first evaluation when that step is unknown) and the later part's from there.

    :param runs: runs of one algorithm and env ID.
    :return: one run per chain of parts, in the order of their first parts.
    """
    parent: dict[int, Run] = {}
    for run in runs:
        found = _continued_folder(run, runs)
        if found is None and run.trained_agent is None and run.seed is not None:
            # Of several earlier parts, the latest one ends right before this one.
            earlier = [
                o
                for o in runs
                if o is not run
                and o.trained_agent is None
                and o.seed == run.seed
                and o.env_steps[-1] < run.env_steps[0]
            ]
            found = max(earlier, key=lambda o: o.env_steps[-1]) if earlier else None
        if found is not None:
            parent[id(run)] = found
    children: dict[int, list[Run]] = {}
    for run in runs:
        if id(run) in parent:
            children.setdefault(id(parent[id(run)]), []).append(run)
    runs, children = _drop_abandoned_continuations(runs, parent, children)
    joined, used = [], set()
    for run in runs:
        if id(run) in parent and len(children[id(parent[id(run)])]) == 1:
            continue  # drawn as part of its first part's chain
        chain = run
        used.add(id(run))
        while len(children.get(id(run), [])) == 1 and id(children[id(run)][0]) not in used:
            (run,) = children[id(run)]
            used.add(id(run))
            chain = _join(chain, run)
        joined.append(chain)
    # Records that contradict each other (parts continuing each other in a circle) join nothing: no run is lost.
    return joined + [run for run in runs if id(run) not in used]


def _drop_abandoned_continuations(
    runs: list[Run], parent: dict[int, Run], children: dict[int, list[Run]]
) -> tuple[list[Run], dict[int, list[Run]]]:
    """Of several continuations of one folder (a continuation killed before its first checkpoint, then the run
    resumed from the folder before it again), keep the one whose chain reaches the furthest step; the others and
    their own continuations are abandoned attempts of the same run, left out with a note."""

    def reach(run: Run, seen: frozenset[int] = frozenset()) -> float:
        below = [reach(c, seen | {id(run)}) for c in children.get(id(run), []) if id(c) not in seen]
        return max([float(run.env_steps[-1]), *below])

    dropped: set[int] = set()

    def drop(run: Run) -> None:
        if id(run) not in dropped:
            dropped.add(id(run))
            for child in children.get(id(run), []):
                drop(child)

    for key, kids in list(children.items()):
        if len(kids) > 1:
            kept = max(kids, key=lambda c: (reach(c), run_number(c.folder)))
            for other in kids:
                if other is not kept:
                    print(
                        f"{PROG}: {other.folder} is an abandoned continuation of {parent[id(other)].folder} "
                        f"({kept.folder} continues it further): left out",
                        file=sys.stderr,
                    )
                    drop(other)
            children[key] = [kept]
    return [r for r in runs if id(r) not in dropped], children


def _join(earlier: Run, later: Run) -> Run:
    cut = later.resume_step if later.resume_step is not None else later.env_steps[0] - 1
    keep_old, keep_new = earlier.env_steps <= cut, later.env_steps > cut
    # A resume may change n_eval_episodes: pad the shorter evaluations with NaN (aggregate skips them).
    episodes = max(earlier.returns.shape[1], later.returns.shape[1])
    old, new = (
        np.pad(r.returns, ((0, 0), (0, episodes - r.returns.shape[1])), constant_values=np.nan)
        for r in (earlier, later)
    )
    return dataclasses.replace(
        earlier,
        env_steps=np.concatenate([earlier.env_steps[keep_old], later.env_steps[keep_new]]),
        returns=np.concatenate([old[keep_old], new[keep_new]]),
    )


def aggregate(runs: list[Run], label: str) -> Curve:
    """Mean ± standard error across runs, on the evaluation steps every run covers.

    Runs evaluated at different steps are linearly interpolated onto the union of their steps between the latest
    first evaluation and the earliest last one: no run is extrapolated (held flat) beyond its own evaluations.
    """
    seeds = [run.seed for run in runs]
    n_seeds = None if any(seed is None for seed in seeds) else len(set(seeds))
    if len(runs) == 1:
        run = runs[0]
        # Each evaluation's episodes; NaN marks the episodes a joined part did not run.
        mean, stderr = np.array([mean_stderr(row[np.isfinite(row)]) for row in run.returns]).reshape(-1, 2).T
        # A single episode draws no band (0, not NaN: the written curves have always held a number there).
        return Curve(label, run.env_steps, mean, np.nan_to_num(stderr, nan=0.0), 1, n_seeds)
    start = max(run.env_steps[0] for run in runs)
    end = min(run.env_steps[-1] for run in runs)
    if start > end:
        spans = ", ".join(f"{run.folder.name}: {int(run.env_steps[0])}-{int(run.env_steps[-1])}" for run in runs)
        raise ValueError(f"{label}: the runs' evaluations do not overlap in environment steps ({spans})")
    steps = np.concatenate([run.env_steps for run in runs])
    grid = np.unique(steps[(steps >= start) & (steps <= end)])
    per_run = np.stack([np.interp(grid, run.env_steps, np.nanmean(run.returns, axis=1)) for run in runs])
    mean, stderr = mean_stderr(per_run, axis=0)
    return Curve(label, grid, mean, stderr, len(runs), n_seeds)


def plot_results(
    path: str | Path,
    out: str | Path,
    title: str | None = None,
    references: list[tuple[str, float]] | None = None,
) -> Path:
    """Draw a sweep's ``results.csv`` (one curve per variant and env) in this module's figure style.

    :param path: the ``results.csv``.
    :param out: the figure path (``.png``, ``.pdf``, ``.svg``).
    :param title: figure title.
    :param references: ``(label, return)`` pairs drawn as dashed horizontal lines (:func:`plot`).
    :return: the figure's path.
    :raises ValueError: not a results file, or no evaluations in it.
    """
    drawn = results_curves(read_results(path))
    if not drawn:
        raise ValueError(f"{path} holds no evaluations to draw")
    return plot(drawn, out, title, references)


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
        draw_curve(ax, curve)
    draw_references(ax, references or [])
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return (mean ± s.e.)")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    # Beside the axes, not on them: a table's nine curves and two floors would cover the lines they name. Placed
    # after tight_layout, which would otherwise shrink the axes to make room for it.
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")  # widened to hold the legend
    plt.close(fig)
    return out


def write_csv(curves: list[Curve], path: str | Path) -> None:
    """Write the curves as CSV rows ``label,env_steps,mean,stderr,n_runs`` (reference curves to ship), LF line
    endings (the csv module's default is CRLF, which shows in diffs of shipped files)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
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
    parser.add_argument(
        "--reference",
        nargs="+",
        action="extend",
        default=[],
        metavar="LABEL=VALUE",
        help="dashed horizontal lines, e.g. 'random actions=119.4'",
    )
    panels = parser.add_argument_group("one panel per env of a results.csv (sb3_core.zoo.panels)")
    panels.add_argument("--by-env", action="store_true", help="a panel per env, a curve per variant in each")
    panels.add_argument(
        "--metric", default="return", choices=["return", "success_rate"], help="what the panels draw (default: return)"
    )
    panels.add_argument("--floors", default=None, help="CSV of per-env floors (env, floor, mean): dashed lines")
    panels.add_argument(
        "--anchor",
        nargs="+",
        action="extend",
        default=[],
        metavar="LABEL=CSV",
        help="a published curve (CSV: env_steps, mean) drawn in every panel",
    )
    args = parser.parse_args(argv)
    by_env = args.by_env or args.floors or args.anchor or args.metric != "return"
    if by_env:
        return _run_by_env(parser, args)
    try:
        references = [parse_reference(text) for text in args.reference]
    except ValueError as e:
        parser.error(str(e))
    if len(args.runs) == 1 and args.runs[0].endswith(".csv"):
        # A sweep's results.csv (sb3_core.zoo.sweep_results): one curve per variant and env.
        try:
            out = plot_results(args.runs[0], args.out, args.title, references)
        except (OSError, ValueError) as e:
            parser.error(str(e))
        print(f"wrote {out}")
        return out
    groups: dict[str, list[Run]] = {}
    missing = [path for path in args.runs if not Path(path).exists()]
    if len(missing) == len(args.runs):
        # Nothing to draw and nothing to explain per folder: one line, not argparse's usage (the syntax was right).
        fail(PROG, "; ".join(f"{path}: {_no_such_run(Path(path))}" for path in missing))
    for path in args.runs:
        try:
            run = load_run(path)
        except FileNotFoundError as e:
            print(f"{PROG}: skipping {path}: {e}", file=sys.stderr)
            continue
        groups.setdefault(run.label, []).append(run)
    if not groups:
        fail(PROG, "none of the given runs has an evaluations.npz yet (each is named above, with why)")
    groups = {label: join_parts(runs) for label, runs in groups.items()}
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


def _run_by_env(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Path:
    from sb3_core.zoo import panels

    if len(args.runs) != 1 or not args.runs[0].endswith(".csv"):
        parser.error("--by-env, --metric, --floors and --anchor draw a sweep's results.csv: give that one file")
    if args.reference or args.labels or args.csv:
        parser.error("--reference, --labels and --csv draw one axes; with --by-env give the floors as --floors CSV")
    try:
        floors = panels.read_floors(args.floors, args.metric) if args.floors else None
        anchors = [panels.read_anchor(text) for text in args.anchor]
        out = panels.plot_by_env(read_results(args.runs[0]), args.out, args.metric, floors, anchors, args.title)
    except (OSError, ValueError) as e:
        parser.error(str(e))
    print(f"wrote {out}")
    return out


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-plot``)."""
    from sb3_core.zoo.cli import fail
    from sb3_core.zoo.config_files import ConfigError

    try:
        run(argv)
    except ConfigError as e:  # e.g. a run file that holds more than data
        fail(PROG, str(e))


if __name__ == "__main__":
    main()
