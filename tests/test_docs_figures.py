"""The figures the README and the docs quote are those of the files they come from, so that neither can drift.

The floors and the final models' returns are read from the results CSVs by column name (a column added to a results
file changes nothing here), the update counts from the packaged configs, and the timings and costs that the home
page (``docs/index.md``) and the Performance page repeat must be the README's. A results file that is rerun, a config
that changes, or one page edited alone fails here with the number to write.
"""

from __future__ import annotations

import csv
import math
import re
import statistics
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

from test_docs import markdown_tables

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
INDEX = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
BENCHMARKS = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
SIX_TASKS = (ROOT / "docs" / "results-six-tasks.md").read_text(encoding="utf-8")
SIX_TASKS_RESULTS = ROOT / "benchmarks" / "results" / "cpu_six_tasks"
CARTPOLE = "DCS/cartpole-swingup-dynamic-medium-v0"
PAPER_ENV = "DCS/cheetah-run-dynamic-medium-v0"  # the README's paper-protocol command and its Python example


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
    over seeds of ``final.csv``'s rows of the table's CoReSAC variant on cartpole (the authors' two-pass update; the
    one-pass ``coresac-joint`` cells are rows of their own)."""
    final = [
        row for row in rows(SIX_TASKS_RESULTS / "final.csv") if row["variant"] == "coresac" and row["env"] == CARTPOLE
    ]
    means = [float(row["mean"]) for row in final]
    assert {row["n_episodes"] for row in final} == {"20"} and len(means) == 3
    figure = mean_se(statistics.mean(means), statistics.stdev(means) / math.sqrt(len(means)))
    assert f"earn {figure}" in flat(README), f"README: the final models earn {figure}"
    assert f"**{figure}** over seeds on 20 validation episodes" in flat(SIX_TASKS)


def _updates(env_id: str, conf: str | None, agent_steps: int | None = None) -> int:
    """The updates a run of the packaged config makes, counted as the progress display counts them."""
    from sb3_core import CoReSAC
    from sb3_core.zoo.defaults import with_defaults
    from sb3_core.zoo.hyperparams import load_hyperparams
    from sb3_core.zoo.progress_display import expected_updates

    entry = with_defaults(load_hyperparams(env_id, "coresac", conf), CoReSAC)
    model = SimpleNamespace(**{k: entry[k] for k in ("learning_starts", "gradient_steps", "update_ratio")})
    updates = expected_updates(model, agent_steps or int(entry["n_timesteps"]))
    assert updates is not None
    return updates


def test_the_update_counts_are_the_configs() -> None:
    cpu_first, cpu_full = _updates(CARTPOLE, "coresac-cpu", 5000), _updates(CARTPOLE, "coresac-cpu")
    paper = _updates(PAPER_ENV, None)
    for page in (README, INDEX):
        assert f"-n 5000` stops at 5,000 agent steps (40K environment steps, {cpu_first:,} updates)" in flat(page)
        assert f"(100K environment steps, {cpu_full:,} updates)" in flat(page)
        assert f"500K environment steps, {paper:,} updates" in flat(page)
    assert f"{paper:,} updates: about 8 days on one AVX2 core" in README  # the Python example's comment


def test_the_paper_protocols_cost_adds_up_and_the_home_page_repeats_it() -> None:
    """The README's reading of the display (s/update, ETA) agrees with the config's update count, the update alone is
    the Performance page's AVX2 default row, and the home page gives the same figures."""
    text = flat(README)
    reading = re.search(
        r"its display showed (?P<s>[\d.]+) s per update, an ETA of (?P<h>\d+) hours \((?P<d>\d+) days\)", text
    )
    assert reading, "README: the paper-protocol command's cost"
    seconds, hours, days = float(reading["s"]), int(reading["h"]), int(reading["d"])
    updates_only = _updates(PAPER_ENV, None) * seconds / 3600
    # The ETA adds the agent steps to the updates: a few percent more.
    assert updates_only <= hours <= 1.05 * updates_only, (hours, updates_only)
    assert days == round(hours / 24)
    assert reading[0] in flat(INDEX), "docs/index.md: the same reading as the README"
    alone = re.search(
        r"one update alone, in `benchmarks/update_throughput.py`: (?P<s>[\d.]+) s on one `AVX2` core", text
    )
    assert alone, "README: the update alone"
    avx2 = [body for head, body in markdown_tables(BENCHMARKS) if head[:3] == ["configuration", "s/update", "CPU-s"]]
    assert len(avx2) == 1, "docs/benchmarks.md: one AVX2 table (configuration | s/update | CPU-s | ...)"
    default_row = next(row for row in avx2[0] if row[0].startswith("**default**"))
    assert default_row[1] == f"**{alone['s']}**", f"docs/benchmarks.md's AVX2 default row has {default_row[1]}"
    assert f"one update alone: {alone['s']} s on one `AVX2` core" in flat(INDEX)


def test_the_home_page_gives_the_readmes_timings() -> None:
    header = "CPU (torch's capability)"
    assert table(INDEX, header) == table(README, header)
    measured = [page for page in (README, INDEX) if "Measured on this project's 2-core VMs" in page]
    assert len(measured) == 2, "both pages say where the timings were measured"


def test_the_test_suites_cost_is_stated_once() -> None:
    """The default suite's time on the walk's machine, the same on the README, the home page and Performance."""
    pattern = r"default suite(?: took|:) (?P<time>\d+ min \d+ s) \((?P<n>\d+) passed, peak (?P<gb>[\d.]+) GB resident\)"
    readme = re.search(pattern, flat(README))
    assert readme, "README: the test suite's cost"
    for name, page in (("docs/index.md", INDEX), ("docs/benchmarks.md", BENCHMARKS)):
        figures = re.search(pattern, flat(page))
        assert figures and figures.groupdict() == readme.groupdict(), f"{name}: the README's {readme[0]}"


def test_a_run_a_script_starts_in_the_background_ignores_sigint() -> None:
    """The README's advice to stop such a run with SIGTERM holds here: a non-interactive shell starts a background
    job with SIGINT ignored, and Python keeps that ignore instead of installing its KeyboardInterrupt handler."""
    for page in (README, INDEX, (ROOT / "docs" / "training.md").read_text(encoding="utf-8")):
        assert "starts with SIGINT ignored, and Python keeps that" in flat(page)
    probe = f"{sys.executable} -c 'import signal; print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)'"
    background = subprocess.run(["sh", "-c", f"{probe} & wait"], capture_output=True, text=True, timeout=60)
    foreground = subprocess.run(["sh", "-c", probe], capture_output=True, text=True, timeout=60)
    assert (background.stdout.strip(), foreground.stdout.strip()) == ("True", "False")
