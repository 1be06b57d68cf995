"""docs/query.md on the demo dataset: the catalog and frame snippets, the table commands, the
syntax error shown, and the benchmark tables against a run of ``tools/bench_query.py``."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.docs.markdown import commands, exec_snippet, find, runs
from tests.docs.shell import fill, python, run_line

DEMO = "uwlpd-demo/dataset.zarr"


def _prelude() -> dict[str, object]:
    """What the snippets take as given: ``ds`` (the demo dataset, open) and its ``catalog``."""
    import uwlpd

    ds = uwlpd.open_dataset(DEMO)
    return {"ds": ds, "catalog": ds.catalog}


@runs(("docs/query.md", "catalog.query("))
def test_the_catalog_snippet_gives_ids_rows_and_a_mask(room: Callable[..., Path]) -> None:
    room("query-catalog")
    names = _prelude()
    ids, rows, mask = exec_snippet(find("docs/query.md", "catalog.query(").text, "docs/query.md", names)
    catalog = names["catalog"]
    assert isinstance(ids, list) and all(isinstance(i, str) for i in ids)
    assert ids == [r["trial_id"] for r in catalog.rows  # type: ignore[attr-defined]
                   if r["source"] == "mug" and r["fill"] >= 60 and r["motion"] != "high"]
    assert isinstance(rows, list) and all(isinstance(r, dict) for r in rows)
    assert isinstance(mask, np.ndarray) and mask.dtype == bool and mask.shape == (len(catalog),)  # type: ignore[arg-type]


@runs(("docs/query.md", "expected a comparison operator"))
def test_the_syntax_error_shown_is_the_parser_s_message() -> None:
    from uwlpd.errors import QuerySyntaxError
    from uwlpd.store.query import parse

    shown = find("docs/query.md", "expected a comparison operator").text.rstrip("\n")
    with pytest.raises(QuerySyntaxError) as info:
        parse('__import__("os")')
    assert str(info.value) == shown


@runs(("docs/query.md", "catalog = ds.catalog"))
def test_the_tables_snippet_makes_pandas_arrow_csv_and_parquet(room: Callable[..., Path]) -> None:
    pytest.importorskip("pyarrow")
    pytest.importorskip("pandas")
    import pyarrow.parquet as pq

    room("query-tables")
    names = _prelude()
    frame, table, text, _ = exec_snippet(find("docs/query.md", "catalog = ds.catalog").text, "docs/query.md", names)
    catalog = names["catalog"]
    assert next(iter(frame.columns)) == "trial_id" and len(frame) == len(catalog)  # type: ignore[attr-defined, arg-type]
    assert table.num_rows == len(catalog)  # type: ignore[attr-defined, arg-type]
    robot = [r["trial_id"] for r in csv.DictReader(io.StringIO(str(text)))]
    assert robot == catalog.query('domain == "robot"')  # type: ignore[attr-defined]
    assert pq.read_table("trials.parquet").column("trial_id").to_pylist() == catalog.query("fill >= 60")  # type: ignore[attr-defined]


@runs(("docs/query.md", "uwlpd query DATASET 'domain =="))
def test_the_table_commands_write_csv_parquet_and_json(room: Callable[..., Path]) -> None:
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    import uwlpd

    room("query-cli")
    outputs = [run_line(fill(c, {"DATASET": DEMO}))
               for c in commands(find("docs/query.md", "uwlpd query DATASET 'domain ==").text)]
    with uwlpd.open_dataset(DEMO) as ds:
        robot, rich = ds.query('domain == "robot"'), ds.query("fill >= 60")
    assert [r["trial_id"] for r in csv.DictReader(io.StringIO(Path("robot.csv").read_text()))] == robot
    assert pq.read_table("trials.parquet").column("trial_id").to_pylist() == rich
    assert [row["trial_id"] for row in json.loads(outputs[2])] == rich


@runs(("docs/query.md", "sel = ds.query_frames("))
def test_the_frame_snippet_selects_frames(room: Callable[..., Path]) -> None:
    pytest.importorskip("pyarrow")
    room("query-frames")
    names = _prelude()
    pairs, table, frames = exec_snippet(find("docs/query.md", "sel = ds.query_frames(").text, "docs/query.md", names)
    assert isinstance(pairs, list) and all(isinstance(t, str) and isinstance(f, int) for t, f in pairs)
    assert table.num_rows == len(pairs) and table.column_names[:2] == ["trial_id", "frame"]  # type: ignore[attr-defined]
    mask = frames.mask('liquid_px > 1000 and source == "mug"')  # type: ignore[attr-defined]
    assert mask.shape == (len(frames),) and int(mask.sum()) == len(pairs)  # type: ignore[arg-type]


@runs(("docs/query.md", "uwlpd query DATASET --frames"))
def test_the_frame_commands_print_ids_and_write_parquet(room: Callable[..., Path]) -> None:
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    import uwlpd

    room("query-frames-cli")
    ids, _ = (run_line(fill(c, {"DATASET": DEMO}))
              for c in commands(find("docs/query.md", "uwlpd query DATASET --frames").text))
    with uwlpd.open_dataset(DEMO) as ds:
        pairs = ds.query_frames('liquid_px > 1000 and source == "mug"').pairs()
        onset = ds.query_frames("onset == true and dropped_before == false").pairs()
    assert ids.splitlines() == [f"{t} {f}" for t, f in pairs]
    table = pq.read_table("frames.parquet")
    assert list(zip(table.column("trial_id").to_pylist(), table.column("frame").to_pylist(), strict=True)) == onset


@pytest.fixture(scope="module")
def bench_query_output() -> str:
    """``tools/bench_query.py`` with 1 timed run per query and per frame query (the docs' run: 200
    and 30). Exit 1 is its verdict that a median reached its target on this machine, not an error."""
    done = python(["tools/bench_query.py", "--runs", "1", "--frame-runs", "1"])
    assert done.returncode in (0, 1), done.stdout + done.stderr
    assert "MISMATCH" not in done.stdout
    return done.stdout


def _table(lines: list[str], header: str) -> list[list[str]]:
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == header.split()[:2])
    rows = []
    for line in lines[start + 1:]:
        if set(line.strip()) <= {"-"}:
            continue
        if not line.strip() or line.startswith(("ratio", "FAIL", "OK")):
            break
        rows.append(line.split())
    return [lines[start].split(), *rows]


@runs(("docs/query.md", "query          hits"), ("docs/query.md", "frame query       hits"))
@pytest.mark.parametrize("first", ["query          hits", "frame query       hits"])
def test_the_benchmark_tables_have_the_tool_s_columns_and_queries(first: str, bench_query_output: str) -> None:
    shown = _table(find("docs/query.md", first).text.splitlines(), first)
    real = _table(bench_query_output.splitlines(), first)
    assert real[0] == shown[0]
    width = len(shown[0]) - (2 if first.startswith("frame") else 1)  # the header's first column is one or two words
    assert [r[:-width] for r in real[1:]] == [r[:-width] for r in shown[1:]]
