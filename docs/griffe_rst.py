"""A griffe extension for the API pages: the reStructuredText bits of the project's docstrings as Markdown.

The docstrings are Sphinx-style (``:param x:`` fields, which mkdocstrings' ``sphinx`` parser reads), and some of them
hold reStructuredText that Markdown would run together into one paragraph: simple tables (``====  ====`` borders)
and literal blocks (a paragraph ending in ``::`` followed by an indented block). This extension, loaded by
``mkdocs.yml``, turns tables into Markdown tables, literal blocks into fenced blocks and cross-reference roles
(``:class:`X```) into inline code, on the docstring text only: the source files are not touched.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")
_ROLE = re.compile(r":(?:py:)?(?:class|func|mod|data|meth|attr|exc|obj|const):`~?([^`]+)`")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _join(text: str, more: str) -> str:
    """Join a cell's continuation line: with a space, or with none inside an unclosed ````code```` span (RST tables
    wrap long literals mid-word)."""
    if not more:
        return text
    return text + ("" if text.count("``") % 2 else " ") + more if text else more


def _simple_table_to_markdown(lines: list[str]) -> list[str]:
    """An RST simple table (three ``===`` borders) as a Markdown pipe table.

    Columns are the runs of ``=`` in the top border. A row whose first column is blank continues the row above
    (RST's multi-line rows), so its cells are joined to that row's (:func:`_join`).
    """
    border = lines[0]
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", border)]

    def cells(line: str) -> list[str]:
        # The last column runs to the end of the line (text may be longer than its border).
        bounds = [(start, spans[k + 1][0] if k + 1 < len(spans) else len(line)) for k, (start, _) in enumerate(spans)]
        return [line[a:b].strip() for a, b in bounds]

    rows: list[list[str]] = []
    for line in lines[1:]:
        if _BORDER.match(line) or not line.strip():
            continue
        row = cells(line)
        if rows and not row[0]:
            rows[-1] = [_join(old, new) for old, new in zip(rows[-1], row)]
        else:
            rows.append(row)
    if not rows:
        return []

    def markdown_row(row: list[str]) -> str:
        return "| " + " | ".join(_ROLE.sub(r"`\1`", cell).replace("|", "\\|") for cell in row) + " |"

    header, *body = rows
    return [markdown_row(header), "|" + "---|" * len(header), *(markdown_row(row) for row in body)]


def rst_to_markdown(text: str) -> str:
    """Fence simple tables and literal blocks; turn roles into inline code."""
    lines, out, i = text.split("\n"), [], 0
    while i < len(lines):
        line = lines[i]
        if _BORDER.match(line):
            # A simple table: top border, header, header border, rows, bottom border (three borders in all).
            borders, j = 0, i
            while j < len(lines) and borders < 3:
                borders += bool(_BORDER.match(lines[j]))
                j += 1
            out += ["", *_simple_table_to_markdown(lines[i:j]), ""]
            i = j
            continue
        stripped = line.rstrip()
        if stripped.endswith("::") and not stripped.lstrip().startswith(":") and i + 1 < len(lines):
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            base = _indent(line)
            if j < len(lines) and _indent(lines[j]) > base:
                k = j
                while k < len(lines) and (not lines[k].strip() or _indent(lines[k]) > base):
                    k += 1
                while k > j and not lines[k - 1].strip():
                    k -= 1
                head = stripped[:-1] if stripped.strip() != "::" else ""
                pad = " " * base
                cut = min(_indent(ln) for ln in lines[j:k] if ln.strip())
                block = [pad + ln[cut:] if ln.strip() else "" for ln in lines[j:k]]
                out += [_ROLE.sub(r"`\1`", head), "", pad + "```", *block, pad + "```"]
                i = k
                continue
        out.append(_ROLE.sub(r"`\1`", line))
        i += 1
    return "\n".join(out)


class RstToMarkdown(griffe.Extension):
    """Rewrite each docstring with :func:`rst_to_markdown` as griffe loads it."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rst_to_markdown(obj.docstring.value)
