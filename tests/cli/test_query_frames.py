"""``uwlpd query --frames``: every output format against the library's answer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.store.frame_table import OUTPUT_COLUMNS

from ..conftest import make_robot, make_sim

EXPRESSION = 'liquid_px > 10 and source == "mug" or domain == "sim" and frame < 2'


@pytest.fixture
def ds(tmp_path: Path) -> Path:
    path = tmp_path / "f.zarr"
    with uwlpd.create_dataset(path, {"name": "frames"}) as w:
        w.add_trial(*make_robot("r0", frames=8, source="mug"))
        w.add_trial(*make_robot("r1", seed=1, frames=6, source="cup"))
        w.add_trial(*make_sim("s0", frames=4))
    return path


def _run(*args: str) -> str:
    result = CliRunner().invoke(cli, list(args))
    assert result.exit_code == 0, result.output
    return result.stdout


def test_formats(ds: Path, tmp_path: Path) -> None:
    with uwlpd.open_dataset(ds) as opened:
        expected = opened.query_frames(EXPRESSION)
        pairs, rows = expected.pairs(), expected.to_rows()
    assert pairs and any(t == "s0" for t, _ in pairs) and not any(t == "r1" for t, _ in pairs)
    ids = _run("query", str(ds), "--frames", EXPRESSION, "--format", "ids").splitlines()
    assert ids == [f"{t} {f}" for t, f in pairs]
    assert json.loads(_run("query", str(ds), "--frames", EXPRESSION, "--json")) == rows
    csv_lines = _run("query", str(ds), "--frames", EXPRESSION, "--format", "csv").splitlines()
    assert csv_lines[0] == ",".join(OUTPUT_COLUMNS) and len(csv_lines) == len(rows) + 1
    table = _run("query", str(ds), "--frames", EXPRESSION).splitlines()
    assert table[0].split()[:2] == ["trial_id", "frame"] and table[-1] == f"({len(rows)} frames)"
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "frames.parquet"
    _run("query", str(ds), "--frames", EXPRESSION, "--format", "parquet", "-o", str(out))
    assert pq.read_table(out).to_pylist() == rows


def test_errors_are_clean(ds: Path) -> None:
    result = CliRunner().invoke(cli, ["query", str(ds), "--frames", "liquid_pix > 1"])
    assert result.exit_code != 0 and "did you mean 'liquid_px'" in result.output
    assert "Traceback" not in result.output
