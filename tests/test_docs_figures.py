"""The figures the README and the docs quote are those of the files they come from, so that neither can drift.

The floors and the final models' returns are read from the results CSVs by column name (a column added to a results
file changes nothing here). A results file that is rerun, or one page edited alone, fails here with the number to
write.
"""

from __future__ import annotations

import csv
import math
import re
import statistics
from pathlib import Path

from test_docs import markdown_tables

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
SIX_TASKS = (ROOT / "docs" / "results-six-tasks.md").read_text(encoding="utf-8")
SIX_TASKS_RESULTS = ROOT / "benchmarks" / "results" / "cpu_six_tasks"
CARTPOLE = "DCS/cartpole-swingup-dynamic-medium-v0"


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def table(text: str, first_header: str) -> list[list[str]]:
    """The rows of the one table of ``text`` whose first header cell starts with ``first_header``."""
    found = [body for head, body in markdown_tables(text) if head[0].startswith(first_header)]
    assert len(found) == 1, f"{len(found)} tables whose first column is {first_header!r}"
    return found[0]


def flat(text: str) -> str:
    """The text with its line breaks as spaces, so that a phrase wrapped over two lines is found."""
    return " ".join(text.split())


def mean_se(mean: str | float, stderr: str | float) -> str:
    return f"{float(mean):.1f} ± {float(stderr):.1f}"


def test_the_readmes_floors_table_is_floors_csv() -> None:
    """One floor each, with its policy and episode count, as ``floors.csv`` has it for the README's task."""
    floors = {row["floor"]: row for row in rows(SIX_TASKS_RESULTS / "floors.csv") if row["env"] == CARTPOLE}
    documented = table(README, "floor (cartpole swingup, dynamic-medium)")
    assert [row[0] for row in documented] == sorted(floors, key=list(floors).index), "one row per floor, in file order"
    for name, policy, value, episodes in documented:
        row = floors[name]
        expected = [row["policy"], mean_se(row["mean"], row["stderr"]), row["n_episodes"]]
        assert [policy, value, episodes] == expected, f"README floor {name!r}: write {expected}"
    # No second value for a floor: the first CPU table's 3-episode constant and its random floor are that page's.
    assert "175.9" not in README and "119.4" not in README


def test_the_six_tasks_floors_table_is_floors_csv() -> None:
    floors = {(row["env"], row["floor"]): row for row in rows(SIX_TASKS_RESULTS / "floors.csv")}
    documented = table(SIX_TASKS, "task (dynamic-medium)")
    assert len(documented) == len({env for env, _ in floors})
    for task, random_cell, constant_cell in documented:
        env = f"DCS/{task.replace(' ', '-')}-dynamic-medium-v0"
        random_row, constant_row = floors[(env, "uniform random")], floors[(env, "best constant")]
        assert random_cell == mean_se(random_row["mean"], random_row["stderr"]), (task, random_cell)
        assert constant_cell.startswith(mean_se(constant_row["mean"], constant_row["stderr"])), (task, constant_cell)
        # The action in brackets is the file's constant: "(-0.4; ...)" for "constant -0.40".
        action = re.match(r"[^(]*\((?P<action>[-+]?[\d.]+)", constant_cell)["action"]
        assert float(action) == float(constant_row["policy"].removeprefix("constant ")), (task, constant_cell)


def test_the_final_models_return_is_final_csv() -> None:
    """The 20-episode figure the README and the six tasks' page compare with the constant floor: mean ± standard error
    over seeds of ``final.csv``'s CoReSAC cartpole rows."""
    final = [
        row for row in rows(SIX_TASKS_RESULTS / "final.csv") if row["algo"] == "coresac" and row["env"] == CARTPOLE
    ]
    means = [float(row["mean"]) for row in final]
    assert {row["n_episodes"] for row in final} == {"20"} and len(means) == 3
    figure = mean_se(statistics.mean(means), statistics.stdev(means) / math.sqrt(len(means)))
    assert f"earn {figure}" in flat(README), f"README: the final models earn {figure}"
    assert f"**{figure}** over seeds on 20 validation episodes" in flat(SIX_TASKS)
