"""A sweep's results: one CSV row per (cell, evaluation), a summary across seeds, and its learning-curve figure.

    python -m sb3_core.zoo.sweep_results sweeps/cpu --summary-steps 50000 100000   # (re)write the files
    python -m sb3_core.zoo.plot sweeps/cpu/results.csv -o sweeps/cpu/curves.png       # draw them (or -o above)

Files written in the sweep folder (:func:`write_results`):

* ``results.csv``: ``algo, variant, env, seed, env_steps, agent_steps, mean_return, std_return, n_episodes,
  finished, run_dir``, one row per evaluation of each cell's newest run folder (a resumed run's
  ``evaluations.npz`` holds the whole curve), ``run_dir`` relative to the sweep folder (files written before it was
  relative hold absolute paths, which read as they are: :func:`~sb3_core.zoo.sweep_folder.read_results`).
  ``std_return`` is the sample standard deviation over that evaluation's episodes; ``env_steps`` are environment (physics) steps, ``agent_steps`` rl_zoo3's. Finished cells
  recorded in ``{folder}/recorded/results.csv`` whose run folders are not here (a sweep continued on another
  machine from a copy of a shipped results folder, see :data:`RECORDED_DIR`) keep their rows.
* ``cells.csv``: ``variant, algo, env, seed, status, agent_steps, attempts, wall_s, unended, trained_s, hosts,
  commits, precisions, cpu_capabilities, machines`` (the last four per attempt, in order; a machine is
  ``HOSTNAME:BOOT``, so a restart on a machine that came back empty shows as a new one),
  one row per cell from its ``sweep_attempts.jsonl``: what each run cost (``wall_s``: training seconds summed over
  its attempts that ended; ``unended``: attempts with no end record, killed with their machine or session, or still
  running, whose time ``wall_s`` cannot hold; ``trained_s``: the seconds behind the cell's newest model, from the
  run folders' own logs, :func:`trained_seconds`), then the world model's health (``contrastive_chance`` = ln(N), the
  contrastive loss at 10K, 20K and 50K environment steps, the first step below 0.9 ln(N):
  :mod:`sb3_core.zoo.world_model_health`); cells of ``{folder}/recorded/cells.csv`` whose folders are not here keep
  theirs.
* ``summary.csv`` and ``summary.md``: per (variant, env) at the chosen environment steps, the mean across seeds of
  each seed's mean return and its standard error (sample std / sqrt(seeds)), as the paper reports; a seed
  without an evaluation at that exact step is left out (``n_seeds`` says how many count).
* with ``--window-steps W``, ``windows.csv`` and ``windows.md``: each cell's mean return over its evaluations in
  each window of W environment steps (:mod:`sb3_core.zoo.window_means`).
* with ``--compare A B``, ``comparison.csv`` and ``comparison.md``: variant A's mean minus variant B's at each summary
  step of each environment both ran, and that gap in standard errors (:mod:`sb3_core.zoo.variant_gap`).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_core.zoo import protocol

# The results rows are read by sweep and plot too: they live in sweep_folder (re-exported here), and the curves of a
# results file in curves, so this module imports them and none of them imports it.
from sb3_core.zoo.curves import results_curves as curves  # noqa: F401  (re-exported: sweep_results.curves)
from sb3_core.zoo.plot import plot_results  # noqa: F401
from sb3_core.zoo.runs import EVALUATIONS_FILE, read_evaluations, run_folders, run_settings
from sb3_core.zoo.seed_statistics import mean_stderr_floats, sample_std
from sb3_core.zoo.sweep_folder import (  # noqa: F401
    ATTEMPTS_FILE,
    CELLS_FILE,
    OPTIONAL_RESULT_COLUMNS,
    RECORDED_DIR,
    RESULT_COLUMNS,
    RESULTS_FILE,
    Cell,
    Variant,
    add_summary_steps_argument,
    cell_state,
    finished_cells,
    is_finished,
    progress_rows,
    read_results,
    recorded_finished_cells,
    relative_run_dir,
    row_float,
    row_int,
    seeds_mean_label,
    steps_label,
)
from sb3_core.zoo.variant_gap import variant_gaps, write_comparison
from sb3_core.zoo.window_means import window_means, write_windows
from sb3_core.zoo.world_model_health import HEALTH_COLUMNS, contrastive_health

PROG = "sb3_core.zoo.sweep_results"

#: Columns of ``summary.csv``.
SUMMARY_COLUMNS = ("algo", "variant", "env", "env_steps", "n_seeds", "mean", "stderr")

#: Columns of ``cells.csv``.
CELL_COLUMNS = (
    "variant",
    "algo",
    "env",
    "seed",
    "status",
    "agent_steps",
    "attempts",
    "wall_s",
    "unended",
    "trained_s",
    "hosts",
    "commits",
    "precisions",
    "cpu_capabilities",
    "machines",
    *HEALTH_COLUMNS,
)

SUMMARY_CSV, SUMMARY_MD = "summary.csv", "summary.md"


@dataclasses.dataclass(frozen=True)
class SummaryRow:
    """Mean ± standard error across seeds of one (variant, env) at one environment step."""

    algo: str
    variant: str
    env: str
    env_steps: int
    n_seeds: int
    mean: float
    stderr: float  # NaN with a single seed


def collect(folder: str | Path) -> list[dict[str, object]]:
    """One row per evaluation of every cell under a sweep folder (see the module docstring).

    :param folder: the sweep folder (``{folder}/{variant}/{EnvName}/seed{S}/{algo}/{EnvName}_{k}``).
    :return: rows keyed by :data:`RESULT_COLUMNS`, sorted by variant, env, seed and step.
    """
    root = Path(folder).resolve()
    rows: list[dict[str, object]] = []
    for seed_dir in sorted(root.glob("*/*/seed*")):
        match = re.fullmatch(r"seed(\d+)", seed_dir.name)
        if not match or not seed_dir.is_dir():
            continue
        variant, seed = seed_dir.parent.parent.name, int(match[1])
        for algo_dir in sorted(p for p in seed_dir.iterdir() if p.is_dir()):
            runs = run_folders(algo_dir, seed_dir.parent.name, with_evaluations=True)
            if not runs:
                continue
            run = runs[-1]  # the newest: a resumed run continues the evaluations of the one before
            settings = run_settings(run)
            env_id = str(settings.get("env") or seed_dir.parent.name.replace("-", "/", 1))
            cell = Cell(Variant(variant, algo_dir.name), env_id, seed, root)
            finished = cell_state(cell).finished is not None
            repeat = protocol.action_repeat(env_id, settings.get("env_kwargs"))
            data = read_evaluations(run / EVALUATIONS_FILE)
            if data is None:  # cut short by a kill while it was written: the cell's rows wait for the next one
                print(f"{PROG}: skipping {run / EVALUATIONS_FILE}: damaged (cut short by a kill?)", file=sys.stderr)
                continue
            results = np.asarray(data["results"], dtype=float).reshape(len(data["timesteps"]), -1)
            # SB3's EvalCallback stores "successes" only where the env reports is_success (the door).
            successes = (
                np.asarray(data["successes"], dtype=float).reshape(len(results), -1)
                if "successes" in data and np.size(data["successes"])
                else None
            )
            for index, (step, returns) in enumerate(zip(np.asarray(data["timesteps"]), results)):
                rows.append(
                    {
                        "algo": algo_dir.name,
                        "variant": variant,
                        "env": env_id,
                        "seed": seed,
                        "env_steps": int(step) * repeat,
                        "agent_steps": int(step),
                        "mean_return": float(returns.mean()),
                        "std_return": sample_std(returns),
                        "n_episodes": len(returns),
                        "finished": finished,
                        "run_dir": relative_run_dir(run, root),
                        "success_rate": f"{successes[index].mean():.3f}" if successes is not None else "",
                    }
                )
    scanned = {(r["variant"], r["env"], r["seed"]) for r in rows}
    for key, recorded in recorded_finished_cells(root).items():
        if key not in scanned:
            rows.extend({**row, "run_dir": relative_run_dir(str(row["run_dir"]), root)} for row in recorded)
    rows.sort(key=lambda r: (str(r["variant"]), str(r["env"]), r["seed"], r["env_steps"]))
    return rows


def collect_cells(folder: str | Path) -> list[dict[str, object]]:
    """One row per cell of a sweep folder from its attempts file (see the module docstring); cells of the previous
    :data:`RECORDED_DIR` ``cells.csv`` whose folders are not here keep their rows."""
    import json

    root = Path(folder).resolve()
    rows: dict[tuple[str, str, str], dict[str, object]] = {}
    for attempts_file in sorted(root.glob(f"*/*/seed*/{ATTEMPTS_FILE}")):
        seed_dir = attempts_file.parent
        records = [json.loads(line) for line in attempts_file.read_text().splitlines() if line.strip()]
        starts = [r for r in records if "argv" in r]
        ends = [r for r in records if "status" in r]
        argv = starts[-1]["argv"] if starts else []
        algo = argv[argv.index("--algo") + 1] if "--algo" in argv else ""
        env = argv[argv.index("--env") + 1] if "--env" in argv else seed_dir.parent.name
        key = (seed_dir.parent.parent.name, env, seed_dir.name.removeprefix("seed"))
        folders = run_folders(seed_dir / algo, env) if algo else []
        rows[key] = {
            "variant": key[0],
            "algo": algo,
            "env": env,
            "seed": key[2],
            "status": ends[-1]["status"] if ends else "running or killed",
            "agent_steps": ends[-1]["steps"] if ends else "",
            "attempts": len(starts),
            "wall_s": round(sum(float(r.get("wall_s", 0.0)) for r in ends), 1),
            "unended": len(starts) - len(ends),
            "trained_s": trained_seconds(folders),
            "hosts": " ".join(sorted({str(r.get("host", "")) for r in starts})),
            # Per attempt, in order ("?" for an attempt recorded before the sweep wrote the field).
            **{
                column: " ".join(str(r.get(field) or "?") for r in starts)
                for column, field in (
                    ("commits", "commit"),
                    ("precisions", "precision"),
                    ("cpu_capabilities", "cpu_capability"),
                    ("machines", "machine"),
                )
            },
            **contrastive_health(folders, env),
        }
    previous = root / RECORDED_DIR / CELLS_FILE
    if previous.is_file():
        with open(previous, newline="") as f:
            for row in csv.DictReader(f):
                # A copy written before a column existed leaves it blank.
                recorded = {**dict.fromkeys(CELL_COLUMNS, ""), **{k: v for k, v in row.items() if k in CELL_COLUMNS}}
                rows.setdefault((row["variant"], row["env"], row["seed"]), recorded)
    return [rows[key] for key in sorted(rows, key=lambda k: (k[0], k[1], int(k[2])))]


def trained_seconds(folders: Sequence[Path]) -> float | str:
    """Training seconds behind the newest run folder's model: its own logged time, plus, along the chain of folders
    it continues (``args.yml``'s ``continues_run``), each earlier folder's time up to the step the next one resumed
    from. Work done after a folder's last checkpoint, lost when its attempt was killed, is not counted; an attempt's
    ``wall_s`` is. The times are SB3's ``time/time_elapsed``, logged every few episodes, so the last minutes of a
    folder are missing.

    :param folders: a cell's run folders, oldest first.
    :return: seconds, rounded to 0.1, or ``""`` where no folder of the chain has logged a time yet.
    """
    # Popped when visited, so a folder counts once even if the records name it twice.
    unvisited = {folder.resolve(): folder for folder in folders}
    folder = unvisited.pop(folders[-1].resolve()) if folders else None
    until: int | None = None
    logged: list[float] = []
    while folder is not None:
        elapsed = _elapsed_until(folder, until)
        if elapsed is not None:
            logged.append(elapsed)
        settings = run_settings(folder)
        previous, step = settings.get("continues_run"), settings.get("resume_step")
        if not previous or step is None:
            break
        folder, until = unvisited.pop((folder / str(previous)).resolve(), None), int(step)
    return round(sum(logged), 1) if logged else ""


def _elapsed_until(run: Path, agent_steps: int | None) -> float | None:
    """The last ``time/time_elapsed`` of a run folder's ``progress.csv`` at or before ``agent_steps`` (``None``: up
    to its last row); ``None`` where no such row records a time."""
    elapsed = None
    for row in progress_rows(run):
        if agent_steps is not None and float(row["time/total_timesteps"]) > agent_steps:
            break
        if row.get("time/time_elapsed"):
            elapsed = float(row["time/time_elapsed"])
    return elapsed


def summarize(rows: Sequence[dict[str, object]], steps: Sequence[int] | None = None) -> list[SummaryRow]:
    """Mean ± standard error across seeds per (variant, env) at the given environment steps.

    :param rows: :func:`collect`'s rows (or ``results.csv`` read back).
    :param steps: environment steps to report; default: for each (variant, env), its last step at which every
        seed has an evaluation.
    :return: one row per (variant, env, step) with at least one seed evaluated at that step.
    """
    groups: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
    for row in rows:
        key = (str(row["variant"]), str(row["env"]), str(row["algo"]))
        by_seed = groups.setdefault(key, {}).setdefault(row_int(row, "seed"), {})
        by_seed[row_int(row, "env_steps")] = row_float(row, "mean_return")
    summary = []
    for (variant, env, algo), returns_by_seed in sorted(groups.items()):
        wanted = steps
        if wanted is None:
            common = set.intersection(*(set(returns) for returns in returns_by_seed.values()))
            wanted = [max(common)] if common else []
        for step in wanted:
            values = [returns[step] for returns in returns_by_seed.values() if step in returns]
            if not values:
                continue
            mean, stderr = mean_stderr_floats(values)
            summary.append(SummaryRow(algo, variant, env, int(step), len(values), mean, stderr))
    return summary


def summary_markdown(summary: Sequence[SummaryRow], steps: Sequence[int] | None = None) -> str:
    """The summary as a Markdown table: a row per (variant, env), a column per environment step.

    :param summary: :func:`summarize`'s rows.
    :param steps: the columns; default: the steps the rows hold. A step no seed has reached yet keeps its column,
        filled with "–", and a table no run has reached yet says so under its header.
    """
    steps = sorted(set(steps) if steps else {row.env_steps for row in summary})
    cells: dict[tuple[str, str, str], dict[int, SummaryRow]] = {}
    for row in summary:
        cells.setdefault((row.variant, row.algo, row.env), {})[row.env_steps] = row
    header = "| variant | algo | env |" + "".join(f" {steps_label(s)} env steps |" for s in steps)
    lines = [header, "|" + "---|" * (3 + len(steps))]
    for (variant, algo, env), by_step in cells.items():
        values = []
        for step in steps:
            cell = by_step.get(step)
            values.append("–" if cell is None else seeds_mean_label(cell.mean, cell.stderr, cell.n_seeds))
        lines.append(f"| {variant} | {algo} | `{env}` | " + " | ".join(values) + " |")
    if not cells:
        lines.append("\nNo run has an evaluation at these steps yet.")
    return "\n".join(lines) + "\n"


def write_results(
    folder: str | Path,
    steps: Sequence[int] | None = None,
    window_steps: int | None = None,
    compare: tuple[str, str] | None = None,
) -> list[Path]:
    """Write ``results.csv``, ``cells.csv``, ``summary.csv`` and ``summary.md`` into the sweep folder, with
    ``window_steps`` each cell's mean return per window too (``windows.csv``, ``windows.md``:
    :mod:`sb3_core.zoo.window_means`), and with ``compare`` the gap between two variants in standard errors
    (``comparison.csv``, ``comparison.md``: :mod:`sb3_core.zoo.variant_gap`).

    :param folder: the sweep folder.
    :param steps: environment steps of the summary (see :func:`summarize`).
    :param window_steps: the windows' width in environment steps; ``None``: no window files.
    :param compare: two variant names ``(a, b)``: the gap ``a - b`` at each summary step; ``None``: no comparison.
    :return: the paths written.
    :raises ValueError: ``window_steps`` is not positive, or ``compare`` names no two variants of the results that
        share an environment (checked before any file is written).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rows = collect(folder)
    # Before any file is written, so that a bad width or variant name leaves the folder as it was.
    means = window_means(rows, window_steps) if window_steps is not None else None
    summary = summarize(rows, steps)
    gaps = variant_gaps(summary, *compare) if compare is not None else None
    results = folder / RESULTS_FILE
    with open(results, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RESULT_COLUMNS + OPTIONAL_RESULT_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({**row, **{key: f"{row[key]:.3f}" for key in ("mean_return", "std_return")}})
    cells = folder / CELLS_FILE
    cell_rows = collect_cells(folder)
    with open(cells, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CELL_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(cell_rows)
    summary_csv = folder / SUMMARY_CSV
    with open(summary_csv, "w", newline="") as f:
        table = csv.writer(f, lineterminator="\n")
        table.writerow(SUMMARY_COLUMNS)
        for s in summary:
            stderr = "" if math.isnan(s.stderr) else f"{s.stderr:.3f}"
            table.writerow([s.algo, s.variant, s.env, s.env_steps, s.n_seeds, f"{s.mean:.3f}", stderr])
    summary_md = folder / SUMMARY_MD
    summary_md.write_text(summary_markdown(summary, steps))
    written = [results, cells, summary_csv, summary_md]
    if means is not None:
        written += write_windows(folder, means)
    if gaps is not None:
        written += write_comparison(folder, gaps)
    from sb3_core.zoo.final_evaluation import write_finals

    written += write_finals(folder)
    return written


def main(argv: list[str] | None = None) -> None:
    """(Re)write a sweep folder's results files (``python -m sb3_core.zoo.sweep_results FOLDER``)."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="the sweep folder (-f of sb3_core.zoo.sweep)")
    add_summary_steps_argument(parser)
    parser.add_argument(
        "--window-steps",
        type=int,
        default=None,
        help="also write each cell's mean return per window of this many environment steps (windows.csv, windows.md)",
    )
    parser.add_argument(
        "--compare",
        nargs=2,
        metavar=("VARIANT_A", "VARIANT_B"),
        default=None,
        help="also write the gap VARIANT_A - VARIANT_B at each summary step, in standard errors "
        "(comparison.csv, comparison.md)",
    )
    parser.add_argument("-o", "--plot", default=None, help="also draw results.csv to this figure")
    args = parser.parse_args(argv)
    if not Path(args.folder).is_dir():
        parser.exit(2, f"{PROG}: error: {args.folder} is not a folder\n")
    try:
        written = write_results(args.folder, args.summary_steps, args.window_steps, args.compare)
    except ValueError as e:  # a bad --window-steps or --compare, refused before any file is written
        parser.exit(2, f"{PROG}: error: {e}\n")
    if args.plot:
        try:
            written.append(plot_results(written[0], args.plot))
        except ValueError as e:
            parser.exit(2, f"{PROG}: error: {e}\n")
    print(f"{PROG}: wrote {', '.join(str(p) for p in written)}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
