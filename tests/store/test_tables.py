"""The catalog as Arrow, pandas, CSV and Parquet tables: same values as the catalog rows, declared types."""

from __future__ import annotations

import csv
import io
import math
import sys
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import MissingDependencyError
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.catalog import Catalog
from uwlpd.store.tables import column_type

from ..conftest import make_robot, make_sim

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pd = pytest.importorskip("pandas")


@pytest.fixture
def ds(tmp_path: Path, info: DatasetInfo) -> Path:
    """Two robot trials (one of collection prior, with target_ml) and a sim trial: fields differ by row."""
    path = tmp_path / "t.zarr"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_robot("r0", source="mug", fill=60, collection="prior"))
        w.add_trial(*make_robot("r1", seed=1, source="cup", fill=90, collection="new"))
        w.add_trial(*make_sim("s0"))
    return path


def catalog_of(path: Path) -> Catalog:
    with uwlpd.open_dataset(path) as d:
        return d.catalog


def test_arrow_matches_the_rows(ds: Path) -> None:
    catalog = catalog_of(ds)
    table = catalog.to_arrow()
    assert table.column_names == catalog.fields and table.num_rows == 3
    for name in catalog.fields:
        assert table.column(name).to_pylist() == [row.get(name) for row in catalog.rows], name
    schema = {f.name: str(f.type) for f in table.schema}
    assert schema["fill"] == "int64" and schema["trial_id"] == "string"
    assert schema["target_ml"] == "double"  # declared float; r0 has 150.0, the others null
    assert schema["liquid_rendered"] == "bool" and schema["reflectivity"] == "double"
    assert schema["onset_frame"] == "int64" and schema["near_m"] == "double"  # declared; null in every row
    assert table.column("target_ml").to_pylist() == [150.0, None, None]
    assert table.column("motion").null_count == 1  # the sim row has no motion


def test_pandas_matches_the_rows_and_arrow(ds: Path) -> None:
    catalog = catalog_of(ds)
    frame = catalog.to_pandas()
    assert list(frame.columns) == catalog.fields and len(frame) == 3
    for name in catalog.fields:
        got = [None if v is pd.NA else v for v in frame[name].tolist()]
        assert got == [row.get(name) for row in catalog.rows], name
    assert str(frame["fill"].dtype) == "Int64" and str(frame["source"].dtype).startswith("string")
    via_arrow = catalog.to_arrow().to_pandas()
    for name in ("fill", "target_ml", "trial_id", "reflectivity"):
        a = [None if (v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))) else v
             for v in via_arrow[name].tolist()]
        b = [None if v is pd.NA else v for v in frame[name].tolist()]
        assert a == b, name


def test_csv_reads_back_with_the_csv_module_and_pandas(ds: Path) -> None:
    catalog = catalog_of(ds)
    text = catalog.to_csv()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [r["trial_id"] for r in rows] == ["r0", "r1", "s0"]
    for got, want in zip(rows, catalog.rows, strict=True):
        for name in catalog.fields:
            value = want.get(name)
            expected = "" if value is None else ("true" if value is True else "false" if value is False
                                                 else str(float(value)) if catalog.types[name] == "float"
                                                 else str(value))
            assert got[name] == expected, name
    read = pd.read_csv(io.StringIO(text))
    assert read["fill"].tolist() == [row["fill"] for row in catalog.rows]


def test_column_types_from_values() -> None:
    assert column_type([1, None, 2]) == "int"
    assert column_type([1, 2.5]) == "float"
    assert column_type([True, None]) == "bool"
    assert column_type([True, 1]) == "str"
    assert column_type([None, None]) == "str"
    # a field the models do not declare takes its type from the values
    catalog = Catalog([{"trial_id": "a", "extra": 1}, {"trial_id": "b", "extra": 2.5}])
    assert catalog.types["extra"] == "float" and catalog.to_arrow().column("extra").to_pylist() == [1.0, 2.5]


def run(*args: str) -> Any:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


def test_query_csv_and_parquet(ds: Path, tmp_path: Path) -> None:
    catalog = catalog_of(ds)
    expected = catalog.subset('domain == "robot"')
    result = run("query", str(ds), 'domain == "robot"', "--format", "csv")
    assert result.exit_code == 0
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [r["trial_id"] for r in rows] == ["r0", "r1"] and list(rows[0]) == catalog.fields
    assert [r["fill"] for r in rows] == ["60", "90"] and [r["source"] for r in rows] == ["mug", "cup"]
    out = tmp_path / "robot.parquet"
    result = run("query", str(ds), 'domain == "robot"', "--format", "parquet", "-o", str(out))
    assert result.exit_code == 0 and result.stdout == ""
    table = pq.read_table(out)
    assert table.equals(expected.to_arrow())
    assert table.column("trial_id").to_pylist() == ["r0", "r1"] and table.column("fill").to_pylist() == [60, 90]
    assert table.schema.equals(catalog.to_arrow().schema)  # a query keeps the catalog's columns and types
    assert not list(tmp_path.glob("*.partial"))


def test_parquet_needs_an_output_file(ds: Path) -> None:
    result = run("query", str(ds), 'domain == "robot"', "--format", "parquet")
    assert result.exit_code == 1 and "-o FILE" in result.stderr and result.stdout == ""


def test_missing_pyarrow_names_the_extra(ds: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(MissingDependencyError, match=r"pip install 'uwlpd\[tables\]'"):
        catalog_of(ds).to_arrow()
    result = run("query", str(ds), "fill > 0", "--format", "parquet", "-o", str(tmp_path / "x.parquet"))
    assert result.exit_code == 1 and "uwlpd[tables]" in result.stderr and not (tmp_path / "x.parquet").exists()
