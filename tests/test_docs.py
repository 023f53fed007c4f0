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
            dict(
                language=language,
                line=start + 1,
                code=textwrap.dedent("\n".join(body)) + "\n",
                norun=previous in NORUN_MARKERS,
            )
        )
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
        [
            "```python",
            "a = 1",
            "```",
            "",
            NORUN,
            "",
            "```python",
            "b = 2",
            "```",
            "```bash",
            "ls",
            "```",
            "    ```python",
            "    c = 3",
            "    ```",
            "<!-- snippet: no-run -->",
            "```python",
            "d = 4",
            "```",
        ]
    )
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
        [sys.executable, "-c", _RUNNER],
        input=json.dumps(blocks),
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, f"an example in {relative} failed:\n{result.stdout}\n{result.stderr}"


def test_site_builds_strictly(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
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


# ------------------------------------------------------------------------------------------------------------------
# The CoReSAC page's default columns are the constructors' signatures (the one source of every default).

_CODE_SPAN = re.compile(r"`([^`]+)`")


def markdown_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """Every pipe table of a page: its header cells and its rows' cells (``\\|`` is a pipe inside a cell)."""

    def cells(line: str) -> list[str]:
        return [cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", line.strip().strip("|"))]

    tables, lines, i = [], text.splitlines(), 0
    while i + 1 < len(lines):
        if lines[i].lstrip().startswith("|") and re.fullmatch(r"\s*\|[\s:|-]+\|\s*", lines[i + 1]):
            j = i + 2
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                j += 1
            tables.append((cells(lines[i]), [cells(line) for line in lines[i + 2 : j]]))
            i = j
        else:
            i += 1
    return tables


def _default_rows(header: str) -> list[tuple[str, str]]:
    """(first cell, default cell) of each row of the coresac.md table whose second column is ``header``."""
    tables = [
        rows
        for head, rows in markdown_tables((DOCS / "coresac.md").read_text(encoding="utf-8"))
        if len(head) > 1 and head[1] == header
    ]
    assert len(tables) == 1, f"coresac.md has {len(tables)} tables with a {header!r} column"
    return [(row[0], row[1]) for row in tables[0]]


def _documented_default(cell: str):
    """The first code span of a default cell, read as a Python literal."""
    import ast

    spans = _CODE_SPAN.findall(cell)
    assert spans, f"no `literal` in the default cell {cell!r}"
    return ast.literal_eval(spans[0])


def _signature_defaults(cls: type) -> dict:
    import inspect

    return {
        name: p.default
        for name, p in inspect.signature(cls.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def test_the_defaults_table_is_coresacs_signature() -> None:
    """Every keyword of ``CoReSAC.__init__`` (but ``env`` and ``_init_setup_model``) has a row, every row a keyword,
    and each row's default is the signature's (same value and type: ``10`` is not ``10.0``)."""
    from sb3_core import CoReSAC
    from sb3_core.zoo.defaults import same_value

    signature = {k: v for k, v in _signature_defaults(CoReSAC).items() if k not in ("env", "_init_setup_model")}
    documented = {}
    for name, default in _default_rows("default"):
        documented[_CODE_SPAN.fullmatch(name)[1]] = _documented_default(default)
    assert not set(signature) - set(documented), f"coresac.md#defaults lacks {sorted(set(signature) - set(documented))}"
    assert not set(documented) - set(signature), f"coresac.md#defaults names {sorted(set(documented) - set(signature))}"
    wrong = {k: (documented[k], signature[k]) for k in signature if not same_value(documented[k], signature[k])}
    assert not wrong, f"coresac.md#defaults (documented, signature): {wrong}"


def test_the_other_options_table_lists_each_default_first() -> None:
    """The "values (default first)" column starts with the default of the constructor that takes the option:
    ``CoReSAC``, or for ``features_extractor_kwargs: key`` / ``policy_kwargs: key`` the extractor's or the policy's."""
    from sb3_core import CoReSAC
    from sb3_core.extractor import CoReFeaturesExtractor
    from sb3_core.policies import CoReSACPolicy
    from sb3_core.zoo.defaults import same_value

    owners = {"": CoReSAC, "features_extractor_kwargs: ": CoReFeaturesExtractor, "policy_kwargs: ": CoReSACPolicy}
    rows = _default_rows("values (default first)")
    assert rows
    for names, values in rows:
        for span in _CODE_SPAN.findall(names):
            prefix = next(p for p in sorted(owners, key=len, reverse=True) if span.startswith(p))
            defaults, option = _signature_defaults(owners[prefix]), span.removeprefix(prefix)
            assert option in defaults, f"coresac.md: {span!r} is no keyword of {owners[prefix].__name__}"
            assert same_value(_documented_default(values), defaults[option]), (
                f"coresac.md: {span} is documented with default {values!r}, the signature has {defaults[option]!r}"
            )


def test_the_other_options_table_lists_the_choices_the_constructor_accepts() -> None:
    """A row of an option that takes one of a few values lists exactly those (``OPTION_CHECKS``, which the
    constructor's check reads), the default first."""
    import ast

    from sb3_core.core_sac import OPTION_CHECKS

    listed = 0
    for names, values in _default_rows("values (default first)"):
        for span in _CODE_SPAN.findall(names):
            check = OPTION_CHECKS.get(span)
            if check is not None and check.choices:
                documented = [ast.literal_eval(value) for value in _CODE_SPAN.findall(values)]
                assert set(documented) == set(check.choices), f"coresac.md: {span} lists {documented}"
                listed += 1
    assert listed >= 4


def test_every_keyword_has_its_docstring_line() -> None:
    import inspect
    import re

    from sb3_core import CoReFeaturesExtractor, CoReSAC, CoReSACPolicy

    for cls in (CoReSAC, CoReSACPolicy, CoReFeaturesExtractor):
        documented = re.findall(r":param (\w+):", cls.__doc__ or "")
        keywords = [name for name in inspect.signature(cls.__init__).parameters if name != "self"]
        assert sorted(documented) == sorted(keywords), cls.__name__


def test_the_table_parser_reads_cells_defaults_and_escaped_pipes() -> None:
    page = 'text\n\n| a | b |\n|---|---|\n| `x` | `(1, "e")`, `2` |\n| y | −\\|A\\| |\n\nafter |\n'
    tables = markdown_tables(page)
    assert tables == [(["a", "b"], [["`x`", '`(1, "e")`, `2`'], ["y", "−|A|"]])]
    assert _documented_default(tables[0][1][0][1]) == (1, "e")
