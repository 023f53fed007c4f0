"""Carry finished cells of one shipped results folder into another, optionally under a new variant name.

A new table that keeps measured cells of an old one (an A/B against a changed default) starts from a results
folder that already holds them; the sweep then skips those cells (``recorded/``, docs/sweeps.md). This is how
``benchmarks/results/cpu_table2/`` got the first table's cells, its CoReSAC rows renamed to the variant they are
now (CoReSAC with the old critic step on Theta at 1e-3):

    python -m sb3_core.zoo.carry_cells benchmarks/results/cpu_table benchmarks/results/cpu_table2 \
        --variant coresac=coresac-theta-1e-3 --variant coresac-joint --variant sac

Rows of variants not named are left out, and with ``--env`` rows of other env IDs; rerunning the command rewrites
the same files. The bf16 A/B (``benchmarks/results/cpu_bf16_ab/``) carries the second table's fp32 CoReSAC cells
on cartpole dynamic-medium:

    python -m sb3_core.zoo.carry_cells benchmarks/results/cpu_table2 benchmarks/results/cpu_bf16_ab \
        --variant coresac=coresac-fp32 --env DCS/cartpole-swingup-dynamic-medium-v0
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from sb3_core.zoo.sweep_results import (
    CELL_COLUMNS,
    CELLS_FILE,
    OPTIONAL_RESULT_COLUMNS,
    RESULT_COLUMNS,
    RESULTS_FILE,
    is_finished,
)


def carry(source: Path, target: Path, renames: dict[str, str], envs: list[str] | None = None) -> tuple[int, int]:
    """Write ``target``'s results and cells files from ``source``'s finished cells of the variants in ``renames``.

    :param source: a results folder written by ``sb3_core.zoo.sweep_results``.
    :param target: the folder to write (created).
    :param renames: old variant name -> name in ``target``.
    :param envs: carry only these env IDs (``None``: all).
    :return: the numbers of result rows and of cells written.
    """
    target.mkdir(parents=True, exist_ok=True)
    with open(source / RESULTS_FILE, newline="") as f:
        results = [row for row in csv.DictReader(f) if row["variant"] in renames and is_finished(row)]
    with open(source / CELLS_FILE, newline="") as f:
        cells = [row for row in csv.DictReader(f) if row["variant"] in renames and row["status"] == "finished"]
    if envs is not None:
        results, cells = ([row for row in rows if row["env"] in envs] for rows in (results, cells))
    for rows, columns, name in (
        (results, RESULT_COLUMNS + OPTIONAL_RESULT_COLUMNS, RESULTS_FILE),
        (cells, CELL_COLUMNS, CELLS_FILE),
    ):
        with open(target / name, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", restval="")
            writer.writeheader()
            writer.writerows({**row, "variant": renames[row["variant"]]} for row in rows)
    return len(results), len(cells)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("source", type=Path, help="results folder to read")
    parser.add_argument("target", type=Path, help="results folder to write")
    parser.add_argument(
        "--variant",
        action="append",
        required=True,
        metavar="OLD[=NEW]",
        help="a variant to carry, and its new name; repeat for each",
    )
    parser.add_argument("--env", nargs="+", default=None, help="carry only these env IDs")
    args = parser.parse_args(argv)
    renames = dict(item.split("=", 1) if "=" in item else (item, item) for item in args.variant)
    n_rows, n_cells = carry(args.source, args.target, renames, args.env)
    print(f"{args.target}: {n_rows} result rows of {n_cells} finished cells")


if __name__ == "__main__":
    main()
