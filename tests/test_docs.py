"""The documentation site (``mkdocs.yml``, ``docs/``): it builds strictly, and its Python examples run.

**Which code blocks run.** Every fenced block whose info string is ``python`` (```` ```python ````) in a page
under ``docs/`` is run by :func:`test_page_examples_run`, in page order, in one fresh interpreter per page (so a
block may use names defined by an earlier block of the same page), with a temporary directory as working directory
(files the examples save land there). Blocks of other languages (``bash``, ``yaml``, plain ```` ``` ````) are never
run. A ``python`` block that must not run (a full-size training run, an example that needs a DAVIS download or a
display) is marked by the HTML comment ``<!-- norun -->`` on the line just before its opening fence (blank lines in
between are allowed); the comment does not show on the site. The README's marker ``<!-- snippet: no-run -->``
is accepted too. Give a ``norun`` block a cheap twin that runs (small
renders, tiny networks, a few steps) where the calls can be shown that way, so the calls stay true. Keep runnable
examples cheap: small renders (``height=40, width=40, render_quality="fast"``, see ``tests/conftest.py``
``SMALL_RENDER``), a few environment steps; show heavy commands as ``bash``.

**The build.** :func:`test_site_builds_strictly` runs ``mkdocs build --strict`` into a temporary directory: a broken
link, a missing page or an API entry (``::: module.Name``) that does not resolve fails it. The ``test`` extra holds
the ``docs`` extra's packages, so the suite always builds the site.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NORUN = "<!-- norun -->"
#: Also accepted: the README's marker (tests/test_readme_snippets.py), so a block moved from the README keeps working.
NORUN_MARKERS = (NORUN, "<!-- snippet: no-run -->")

_FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})(?P<info>[^\n`]*)$")


def code_blocks(text: str) -> list[dict]:
    """Fenced code blocks of a Markdown page: ``language``, ``line`` (1-based, of the first code line), ``code``,
    ``norun`` (the block is preceded by the ``<!-- norun -->`` marker)."""
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        match = _FENCE.match(lines[i])
        if not match:
            i += 1
            continue
        fence, indent = match["fence"], match["indent"]
        language = match["info"].strip().split(" ")[0].lstrip(".").lower() if match["info"].strip() else ""
        previous = next((lines[k].strip() for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        start, j = i + 1, i + 1
        while j < len(lines) and not (
            lines[j].strip().startswith(fence[0] * len(fence)) and set(lines[j].strip()) == {fence[0]}
        ):
            j += 1
        if j == len(lines):
            raise ValueError(f"unclosed code fence at line {i + 1}")
        body = [line[len(indent) :] if line.startswith(indent) else line for line in lines[start:j]]
        blocks.append(
            dict(language=language, line=start + 1, code=textwrap.dedent("\n".join(body)) + "\n",
                 norun=previous in NORUN_MARKERS)
        )  # fmt: skip
        i = j + 1
    return blocks


def pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def runnable(page: Path) -> list[dict]:
    return [b for b in code_blocks(page.read_text(encoding="utf-8")) if b["language"] == "python" and not b["norun"]]


PAGES_WITH_EXAMPLES = [page for page in pages() if runnable(page)]

# The child interpreter: runs each block with its page and line as the file name, so a traceback points into docs/.
_RUNNER = """
import json, sys
blocks = json.loads(sys.stdin.read())
namespace = {"__name__": "__main__"}
for block in blocks:
    exec(compile(block["code"], f"{block['page']}:{block['line']}", "exec"), namespace)
"""


def test_the_marker_parser_sees_norun_and_languages() -> None:
    text = "\n".join(
        ["```python", "a = 1", "```", "", NORUN, "", "```python", "b = 2", "```", "```bash", "ls", "```",
         "    ```python", "    c = 3", "    ```", "<!-- snippet: no-run -->", "```python", "d = 4", "```"]
    )  # fmt: skip
    blocks = code_blocks(text)
    assert [(b["language"], b["norun"], b["code"]) for b in blocks] == [
        ("python", False, "a = 1\n"),
        ("python", True, "b = 2\n"),
        ("bash", False, "ls\n"),
        ("python", False, "c = 3\n"),
        ("python", True, "d = 4\n"),
    ]
    assert blocks[0]["line"] == 2


def test_every_page_is_in_the_nav_and_examples_exist() -> None:
    import yaml

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))

    def walk(nav):
        for item in nav:
            for value in item.values() if isinstance(item, dict) else [item]:
                yield from walk(value) if isinstance(value, list) else [value]

    in_nav = set(walk(config["nav"]))
    assert in_nav == {str(page.relative_to(DOCS)) for page in pages()}
    assert PAGES_WITH_EXAMPLES, "no runnable python block found in docs/"


@pytest.mark.parametrize("page", PAGES_WITH_EXAMPLES, ids=lambda page: str(page.relative_to(DOCS)))
def test_page_examples_run(page: Path, tmp_path: Path) -> None:
    relative = str(page.relative_to(ROOT))
    blocks = [dict(block, page=relative) for block in runnable(page)]
    # One torch thread, as the tests' one_torch_thread fixture: tiny networks on a shared 2-core machine.
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    result = subprocess.run(
        [sys.executable, "-c", _RUNNER], input=json.dumps(blocks), cwd=tmp_path, env=env, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, f"an example in {relative} failed:\n{result.stdout}\n{result.stderr}"


def test_site_builds_strictly(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stdout}\n{result.stderr}"
    api = (tmp_path / "site" / "api" / "sb3_core" / "index.html").read_text(encoding="utf-8")
    # The listed members, inherited ones included (SB3 defines predict, save and load).
    for member in ("learn", "predict", "train", "save", "load"):
        assert f'id="sb3_core.core_sac.CoReSAC.{member}"' in api, member
    # The docstring's RST defaults table is an HTML table, not a preformatted block cut off at the page width.
    table = api[api.index("critic gradient into Theta") - 3000 : api.index("critic gradient into Theta")]
    assert "<table>" in table and "<pre" not in table[table.rindex("<table>") :]


def test_page_figures_are_the_results_they_copy() -> None:
    """``docs/images/<folder>_curves.png`` is a copy of ``benchmarks/results/<folder>/curves.png``, there because
    ``mkdocs --strict`` serves only ``docs/``: a stop that refreshes the results figure and not its copy fails here."""
    copies = sorted((DOCS / "images").glob("*_curves.png"))
    assert copies, "no results figure under docs/images/"
    for copy in copies:
        source = ROOT / "benchmarks" / "results" / copy.name.removesuffix("_curves.png") / "curves.png"
        missing = f"{copy.relative_to(ROOT)} names no results folder: {source.relative_to(ROOT)} is missing"
        assert source.is_file(), missing
        assert copy.read_bytes() == source.read_bytes(), (
            f"{copy.relative_to(ROOT)} differs from {source.relative_to(ROOT)}: copy the results figure over it"
        )
