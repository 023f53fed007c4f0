"""The final evaluation of a sweep's cells: each finished cell's final model on ``N`` validation episodes.

The periodic evaluations (``evaluations.npz``, 5 episodes each) draw the curves; a table's number wants more
episodes of the final policy. ``python -m sb3_core.zoo.sweep ... --final-episodes 20`` (or ``final_episodes: 20`` in
a grid file) runs ``sb3_core.zoo.evaluate`` on each cell's final model once it is finished, seeded with the cell's
seed, and writes ``final_evaluation.json`` into the cell folder. ``sb3_core.zoo.sweep_results`` then writes:

* ``final.csv``: ``variant, algo, env, seed, n_episodes, mean, stderr, model`` per cell;
* ``final.md``: per (variant, env) the mean ± standard error over seeds of each seed's final mean, and per variant
  the mean over envs (per seed, the mean of its envs' finals, then mean ± s.e. over the seeds that have them all),
  the paper's multi-task number.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_core.zoo.runs import final_model
from sb3_core.zoo.seed_statistics import mean_stderr_floats
from sb3_core.zoo.sweep_folder import RECORDED_DIR, Cell, cell_state, relative_run_dir

#: In each cell folder: the final model's evaluation.
FINAL_FILE = "final_evaluation.json"
#: Written by ``sb3_core.zoo.sweep_results``.
FINAL_CSV, FINAL_MD = "final.csv", "final.md"
FINAL_COLUMNS = ("variant", "algo", "env", "seed", "n_episodes", "mean", "stderr", "model")


def needs_final_evaluation(cell: Cell, episodes: int) -> bool:
    """Whether a finished cell lacks its final evaluation on ``episodes`` episodes (of its current final model)."""
    model = _final_model(cell)
    # No final model here: not finished, or finished on another machine (``recorded/``), whose row in
    # ``recorded/final.csv`` stands; evaluating it here could only fail.
    if episodes <= 0 or model is None:
        return False
    record = read_record(cell.log_folder / FINAL_FILE)
    return record is None or record.get("n_episodes") != episodes or record.get("model") != str(model)


def evaluate_final(cell: Cell, episodes: int, gym_packages: Sequence[str] = ()) -> dict[str, Any]:
    """Evaluate a finished cell's final model on ``episodes`` validation episodes, seeded with the cell's seed, and
    write ``final_evaluation.json`` (atomically).

    :param cell: the finished cell.
    :param episodes: validation episodes to evaluate on.
    :param gym_packages: modules that register the cell's env (the training's ``--gym-packages``).
    :raises RuntimeError: the cell is not finished, or the evaluation failed (the error is the evaluate tool's; a
        plain exception, so that a Ray worker reports it instead of dying and being retried).
    """
    from sb3_core.zoo import evaluate

    model = _final_model(cell)
    if model is None:
        raise RuntimeError(f"{cell.label}: not finished, no final model to evaluate")
    argv = [
        "--algo",
        cell.variant.algo,
        "--env",
        cell.env_id,
        "--model",
        str(model),
        "-n",
        str(episodes),
        "--seed",
        str(cell.seed),
        "--no-progress",
        "--num-threads",
        "1",
    ]
    if gym_packages:
        argv += ["--gym-packages", *gym_packages]
    try:
        record = evaluate.run(argv)
    except SystemExit as e:  # the tool's one-line error is on stderr already
        raise RuntimeError(
            f"{cell.label}: the final evaluation of {model} failed (sb3_core.zoo.evaluate exited with code {e.code})"
        ) from None
    kept = {
        key: record[key] for key in ("mean", "stderr", "std", "n_episodes", "returns", "seed", "split", "num_timesteps")
    }
    kept.update(model=str(model), variant=cell.variant.name, algo=cell.variant.algo, env=cell.env_id)
    path = cell.log_folder / FINAL_FILE
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(kept, indent=1) + "\n")
    partial.replace(path)
    return kept


def _final_model(cell: Cell) -> Path | None:
    state = cell_state(cell)
    if state.finished is None:
        return None
    model = final_model(state.finished, cell.env_id)
    return model if model.is_file() else None


def read_record(path: Path) -> dict[str, Any] | None:
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


# ---------------------------------------------------------------------------------------------------- tables
def collect_finals(folder: str | Path) -> list[dict[str, Any]]:
    """One row per cell of a sweep folder with a final evaluation; rows of ``recorded/final.csv`` whose cells have
    none here are kept (cells finished on another machine)."""
    root = Path(folder)
    rows: dict[tuple[str, str, str], dict[str, Any]] = {}
    for path in sorted(root.glob(f"*/*/seed*/{FINAL_FILE}")):
        record = read_record(path)
        if record is None or "env" not in record:
            continue
        key = (str(record["variant"]), str(record["env"]), path.parent.name.removeprefix("seed"))
        rows[key] = {
            "variant": key[0],
            "algo": record["algo"],
            "env": key[1],
            "seed": key[2],
            "n_episodes": record["n_episodes"],
            "mean": round(float(record["mean"]), 3),
            "stderr": round(float(record["stderr"]), 3),
            # Relative to the sweep folder, as results.csv's run_dir: no machine's absolute path ships.
            "model": relative_run_dir(record["model"], root) if record.get("model") else "",
        }
    recorded = root / RECORDED_DIR / FINAL_CSV
    if recorded.is_file():
        with open(recorded, newline="") as f:
            for row in csv.DictReader(f):
                rows.setdefault((row["variant"], row["env"], row["seed"]), dict(row))
    return [rows[key] for key in sorted(rows, key=lambda k: (k[0], k[1], int(k[2])))]


def final_table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (variant, env) and per variant over its envs: mean ± s.e. over seeds (see the module docstring)."""
    table: list[dict[str, Any]] = []
    for variant in sorted({row["variant"] for row in rows}):
        mine = [row for row in rows if row["variant"] == variant]
        envs = sorted({row["env"] for row in mine})
        for env in envs:
            values = [float(row["mean"]) for row in mine if row["env"] == env]
            table.append({"variant": variant, "env": env, **_mean_stderr(values)})
        if len(envs) > 1:
            by_seed: dict[str, dict[str, float]] = {}
            for row in mine:
                by_seed.setdefault(str(row["seed"]), {})[row["env"]] = float(row["mean"])
            complete = [float(np.mean(list(v.values()))) for v in by_seed.values() if set(v) == set(envs)]
            table.append({"variant": variant, "env": f"mean over {len(envs)} envs", **_mean_stderr(complete)})
    return table


def _mean_stderr(values: Sequence[float]) -> dict[str, Any]:
    mean, stderr = mean_stderr_floats(values)
    return {"n_seeds": len(values), "mean": mean, "stderr": stderr}


def write_finals(folder: str | Path) -> list[Path]:
    """Write ``final.csv`` and ``final.md`` (nothing when no cell has a final evaluation)."""
    rows = collect_finals(folder)
    if not rows:
        return []
    folder = Path(folder)
    with open(folder / FINAL_CSV, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FINAL_COLUMNS, lineterminator="\n", extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    episodes = sorted({str(row["n_episodes"]) for row in rows})
    lines = [
        f"Final models on {'/'.join(episodes)} validation episodes each: mean ± s.e. over seeds.",
        "",
        "| variant | env | final return | seeds |",
        "|---|---|---|---|",
    ]
    for entry in final_table(rows):
        value = (
            "–"
            if not entry["n_seeds"]
            else (
                f"{entry['mean']:.1f}"
                if math.isnan(entry["stderr"])
                else f"{entry['mean']:.1f} ± {entry['stderr']:.1f}"
            )
        )
        lines.append(f"| {entry['variant']} | `{entry['env']}` | {value} | {entry['n_seeds']} |")
    (folder / FINAL_MD).write_text("\n".join(lines) + "\n")
    return [folder / FINAL_CSV, folder / FINAL_MD]
