"""The fenced blocks and tables of README.md and docs/*.md, with the markers written before them.

A block is either run by a test of this room (which names it with :func:`runs`) or marked in
the markdown with an HTML comment on the line before its fence:

- ``<!-- docs-test: covered by tests/x/test_y.py::test_z -->``: another test runs or checks
  what the block shows (several targets separated by ", "; ``::test`` may be left out);
- ``<!-- docs-test: not run (why) -->``: it cannot run here (a network service, a GUI).

A table of figures may be preceded by ``<!-- figures: ... -->`` (see ``test_figures.py``).
"""

from __future__ import annotations

import itertools
import re
import shlex
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

ROOT = Path(__file__).resolve().parents[2]
DOCS = ("README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")))

FENCE = re.compile(r"^(?P<indent>\s*)```(?P<lang>[\w+-]*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*(?P<kind>docs-test|figures):\s*(?P<text>.*?)\s*-->\s*$")
HEADING = re.compile(r"^(#{1,6})\s+(.*)$")


@dataclass(frozen=True)
class Block:
    """One fenced block: where it is, its info string, its text and the marker before it."""

    path: str
    line: int
    lang: str
    text: str
    marker: str | None
    section: str

    @property
    def first(self) -> str:
        """Its first non-empty line, stripped."""
        return next((line.strip() for line in self.text.splitlines() if line.strip()), "")

    def __str__(self) -> str:
        return f"{self.path}:{self.line} ({self.first[:60]!r})"


@dataclass(frozen=True)
class Table:
    """One markdown table: its lines, the marker before it and the text of its section."""

    path: str
    line: int
    rows: list[list[str]]
    marker: str | None
    section_title: str
    section_text: str


def _marker_before(lines: list[str], index: int, kind: str) -> str | None:
    """The text of a ``kind`` marker on the last non-blank line before ``lines[index]``."""
    j = index - 1
    while j >= 0 and not lines[j].strip():
        j -= 1
    match = MARKER.match(lines[j]) if j >= 0 else None
    return match["text"] if match and match["kind"] == kind else None


def blocks(path: str) -> list[Block]:
    """The fenced blocks of one markdown file (``path`` relative to the repository root)."""
    lines = (ROOT / path).read_text().splitlines()
    out, section, i = [], "", 0
    while i < len(lines):
        heading = HEADING.match(lines[i])
        if heading:
            section = heading[2].strip()
        fence = FENCE.match(lines[i])
        if not fence:
            i += 1
            continue
        indent, start = len(fence["indent"]), i
        i += 1
        body = []
        while i < len(lines) and lines[i].strip() != "```":
            line = lines[i]
            body.append(line[indent:] if not line[:indent].strip() else line.lstrip())
            i += 1
        out.append(Block(path, start + 1, fence["lang"], "\n".join(body) + "\n",
                         _marker_before(lines, start, "docs-test"), section))
        i += 1
    return out


def all_blocks() -> list[Block]:
    """Every fenced block of README.md and docs/*.md."""
    return [block for path in DOCS for block in blocks(path)]


def find(path: str, start: str) -> Block:
    """The one block of ``path`` whose text (blank lines before it left out) starts with ``start``."""
    found = [b for b in blocks(path) if b.text.lstrip("\n").startswith(start)]
    assert len(found) == 1, f"{len(found)} blocks of {path} start with {start!r}"
    return found[0]


def tables(path: str) -> list[Table]:
    """The markdown tables of one file, each with the text of the section it is in."""
    lines = (ROOT / path).read_text().splitlines()
    starts = [0] + [i for i, line in enumerate(lines) if HEADING.match(line)] + [len(lines)]
    out = []
    for a, b in itertools.pairwise(starts):
        title = HEADING.match(lines[a])[2] if HEADING.match(lines[a]) else ""  # type: ignore[index]
        text = "\n".join(lines[a:b])
        i, in_fence = a, False
        while i < b:
            if FENCE.match(lines[i]) or lines[i].strip() == "```":
                in_fence = not in_fence
            if not in_fence and lines[i].startswith("|") and i + 1 < b and re.match(r"^\|[-:| ]+\|$", lines[i + 1]):
                start = i
                rows = []
                while i < b and lines[i].startswith("|"):
                    rows.append([cell.strip() for cell in lines[i].strip().strip("|").split("|")])
                    i += 1
                out.append(Table(path, start + 1, [rows[0], *rows[2:]], _marker_before(lines, start, "figures"),
                                 title, text))
                continue
            i += 1
    return out


def commands(block: str) -> list[list[str]]:
    """Shell commands of a block: continuation lines joined, comments dropped."""
    lines = block.replace("\\\n", " ").splitlines()
    return [words for words in (shlex.split(line, comments=True) for line in lines) if words]


REGISTRY: dict[tuple[str, str], list[str]] = {}
"""(file, start of its text) of each block -> the tests of this room that run it."""

F = TypeVar("F", bound=Callable[..., object])


def runs(*keys: tuple[str, str]) -> Callable[[F], F]:
    """Decorate a test that runs (or checks) the blocks ``(file, start of the block's text)``."""
    def mark(test: F) -> F:
        for key in keys:
            REGISTRY.setdefault(key, []).append(f"{test.__module__}::{getattr(test, '__name__', '?')}")
        return test
    return mark


def iter_registered() -> Iterator[tuple[tuple[str, str], Block]]:
    """Each registered key with the block it names."""
    for key in REGISTRY:
        yield key, find(*key)


def exec_snippet(text: str, filename: str, names: dict[str, object]) -> list[object]:
    """Run a Python snippet statement by statement in ``names``; the values of its bare
    expressions (``sel.pairs()``, ``batch["thermal"].shape``), in order."""
    import ast

    values = []
    for node in ast.parse(text, filename).body:
        if isinstance(node, ast.Expr):
            values.append(eval(compile(ast.Expression(node.value), filename, "eval"), names))
        else:
            exec(compile(ast.Module([node], type_ignores=[]), filename, "exec"), names)
    return values
