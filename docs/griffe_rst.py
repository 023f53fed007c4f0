"""A griffe extension for the API pages: the reStructuredText bits of the project's docstrings as Markdown.

The docstrings are Sphinx-style (``:param x:`` fields, which mkdocstrings' ``sphinx`` parser reads), and some of them
hold reStructuredText that Markdown would run together into one paragraph: simple tables (``====  ====`` borders)
and literal blocks (a paragraph ending in ``::`` followed by an indented block). This extension, loaded by
``mkdocs.yml``, turns those into fenced blocks and cross-reference roles (``:class:`X```) into inline code, on the
docstring text only: the source files are not touched.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")
_ROLE = re.compile(r":(?:py:)?(?:class|func|mod|data|meth|attr|exc|obj|const):`~?([^`]+)`")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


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
            pad = " " * _indent(line)
            out += [pad + "```text", *lines[i:j], pad + "```"]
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
