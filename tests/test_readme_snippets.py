"""Every ```python block of README.md runs, each in a fresh interpreter, as a reader would paste it.

A block not meant to run is preceded by the line ``<!-- snippet: no-run -->``. A block written with a real training
budget runs with the smaller count of :data:`SHRINK` (the README shows what a user runs; the test only needs the
code to work), and a :data:`SHRINK` entry that matches no block fails, so the table cannot go stale silently.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).parent.parent / "README.md"
NO_RUN = "<!-- snippet: no-run -->"

#: Text in a block -> what the test runs instead (training budgets -> a few hundred steps, no updates needed).
SHRINK = {
    "model.learn(125_000, progress_bar=True)": "model.learn(40, progress_bar=True)",
    'gym.make("DCS/cheetah-run-dynamic-medium-v0")': 'gym.make("DCS/cheetah-run-dynamic-medium-v0", render_quality="fast")',
    'CoReSAC("CnnPolicy", env, verbose=1)': 'CoReSAC("CnnPolicy", env, verbose=1, buffer_size=2_000)',
}

#: Seconds one block may take on a loaded 2-core machine.
TIMEOUT = 300


def python_blocks(text: str) -> list[tuple[int, str, bool]]:
    """``(line, code, runs)`` for each ```python block: its first line number and whether it is meant to run."""
    blocks = []
    for match in re.finditer(r"^```python\n(.*?)^```", text, re.S | re.M):
        line = text.count("\n", 0, match.start()) + 1
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
        blocks.append((line, match.group(1), before != NO_RUN))
    return blocks


BLOCKS = python_blocks(README.read_text())


def test_the_readme_has_runnable_blocks_and_every_shrink_entry_is_used():
    runnable = [code for _, code, runs in BLOCKS if runs]
    assert runnable, "README.md has no runnable python block"
    unused = [key for key in SHRINK if not any(key in code for code in runnable)]
    assert not unused, f"SHRINK entries that match no README block (update tests/test_readme_snippets.py): {unused}"


@pytest.mark.parametrize(
    "line, code", [pytest.param(line, code, id=f"README.md:{line}") for line, code, runs in BLOCKS if runs]
)
def test_readme_block_runs(line, code, tmp_path):
    for text, smaller in SHRINK.items():
        code = code.replace(text, smaller)
    script = tmp_path / f"readme_line_{line}.py"
    script.write_text(code)
    # A fresh interpreter in an empty folder: nothing imported or defined by an earlier block or by pytest.
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    try:
        result = subprocess.run(
            [sys.executable, str(script)], cwd=tmp_path, env=environ, capture_output=True, text=True, timeout=TIMEOUT
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"README.md:{line}: ran past {TIMEOUT} s; shrink its step count in SHRINK or mark it {NO_RUN}")
    assert result.returncode == 0, f"README.md:{line} failed:\n{code}\n{result.stderr[-3000:]}"
