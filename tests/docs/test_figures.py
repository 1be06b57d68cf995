"""Every table of measured figures in docs/ names, in its own section, the command and the
commit that produced it: a command in backticks and a commit hash of 7+ hex digits that git
knows (where the checkout has its history).

Tables that hold no measurement
(specifications, parameter values, counts) are not figures; ``FIGURE`` and ``MEASURED`` say
which cells are.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.docs.markdown import DOCS, ROOT, Table, tables

_UNIT = r"(?:x|s|ms|us|µs|%|MB|GB|kB|MB/s|GB/s|dB|frames/s|reads/s)"
_VALUE = rf"-?\d[\d,]*(?:\.\d+)?(?:\s*{_UNIT})?"
FIGURE = re.compile(rf"^{_VALUE}(?:\s*[-–/,]\s*{_VALUE})*(?:\s+\([^)]*\))?$")
"""A cell that is a figure: numbers (with units, ranges, pairs) and at most a note in brackets."""
MEASURED = re.compile(rf"\d\.\d|\d\s*{_UNIT}(?!\w)")
"""What makes it a measurement rather than a count or a setting: a decimal or a unit."""

COMMAND = re.compile(r"`(?:nice [^`]*|PYTHONPATH=[^`]*|\.venv/bin/python [^`]*|python [^`]*|uwlpd [^`]*"
                     r"|tools/[\w/]+\.py[^`]*|pytest [^`]*|tests/[\w/]+\.py[^`]*)`")
COMMIT = re.compile(r"(?<![\w-])(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])")


def _cells(table: Table) -> list[str]:
    """The body cells of a table, without code spans and emphasis."""
    return [re.sub(r"`[^`]*`", "", cell).replace("*", "").strip() for row in table.rows[1:] for cell in row]


def figure_tables() -> list[Table]:
    """The tables of docs/ with at least one measured figure in their body."""
    return [t for path in DOCS if path.startswith("docs/") for t in tables(path)
            if any(FIGURE.match(cell) and MEASURED.search(cell) for cell in _cells(t))]


def test_the_figure_tables_are_found() -> None:
    found = [(t.path, t.section_title) for t in figure_tables()]
    assert ("docs/results.md", "Numbers (2-core machine, quiet but for a test run beside it; 2026-12-16, "
            "commit 919573e)") in found
    assert ("docs/pipeline.md", "Ground truth (`uwlpd.groundtruth`)") in found
    assert len(found) > 15 and len(set(found)) > 10


def test_every_table_of_figures_names_its_command_and_commit() -> None:
    missing = []
    for table in figure_tables():
        if not COMMAND.search(table.section_text) or not COMMIT.search(table.section_text):
            missing.append(f"{table.path}:{table.line} (section {table.section_title!r})")
    assert not missing, "tables of figures without a command and a commit in their section:\n" + "\n".join(missing)


def test_the_commits_named_next_to_figures_exist() -> None:
    git = shutil.which("git")
    if git is None or not (ROOT / ".git").exists():
        pytest.skip("no git history in this checkout")
    hashes = sorted({h for t in figure_tables() for h in COMMIT.findall(t.section_text)})
    assert hashes
    answer = subprocess.run([git, "cat-file", "--batch-check"], input="".join(f"{h}^{{commit}}\n" for h in hashes),
                            capture_output=True, text=True, cwd=ROOT, check=True).stdout.splitlines()
    unknown = [h for h, line in zip(hashes, answer, strict=True) if line.endswith("missing")]
    assert not unknown, f"commits named next to figures that git does not know: {unknown}"


def test_no_table_of_figures_is_exempted() -> None:
    markers = {(t.path, t.line, t.marker) for path in DOCS for t in tables(path) if t.marker is not None}
    assert not markers, markers
