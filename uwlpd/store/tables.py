"""The catalog as a table for other tools: Arrow, pandas, CSV and Parquet.

A column's type is the one the TrialMeta models declare for the field (over both domains: a
field that is an int in one and a float in the other is a float), so tables of two datasets,
or of a query and its whole catalog, have the same types. A field the models do not declare
takes its type from its values over the whole catalog:

- ``bool``: every non-null value is a bool;
- ``int`` (int64): every non-null value is an int (never a bool);
- ``float`` (float64): ints and floats mixed, or floats only;
- ``str``: strings, or values of mixed families (bools, numbers and strings), written as text;
- a column of nulls only is ``str``.

Missing values are nulls (Arrow), ``<NA>`` in pandas' nullable dtypes (``boolean``, ``Int64``,
``Float64``, ``string``), and empty cells in CSV. pyarrow and pandas are optional (the ``tables``
extra) and imported on first use.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from typing import Any, Literal

from uwlpd.errors import require

ColumnType = Literal["bool", "int", "float", "str"]
Scalar = str | int | float | bool | None

_ARROW_TYPES = {"bool": "bool_", "int": "int64", "float": "float64", "str": "string"}
_PANDAS_TYPES = {"bool": "boolean", "int": "Int64", "float": "Float64", "str": "string"}


def column_type(values: Sequence[Scalar]) -> ColumnType:
    """The table type of one catalog column (see the module docstring)."""
    families = {family(v) for v in values if v is not None}
    if families == {"bool"}:
        return "bool"
    if families == {"int"}:
        return "int"
    if families and families <= {"int", "float"}:
        return "float"
    return "str"


def family(value: Scalar) -> str:
    """The family of a value: ``bool``, ``int``, ``float`` or ``str`` (anything else)."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    return "str"


def cast_column(values: Sequence[Scalar], kind: ColumnType) -> list[Scalar]:
    """Values converted to ``kind`` (ints to float for ``float``, anything to text for ``str``)."""
    if kind == "float":
        return [None if v is None else float(v) for v in values]
    if kind == "str":
        return [None if v is None else (_text(v)) for v in values]
    return list(values)


def _text(value: Scalar) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def to_arrow(columns: Mapping[str, Sequence[Scalar]], types: Mapping[str, ColumnType]) -> Any:
    """A ``pyarrow.Table`` of the columns, typed by ``types``.

    Raises:
        MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
    """
    pa: Any = require("pyarrow", "tables")
    arrays = [pa.array(cast_column(values, types[name]), type=getattr(pa, _ARROW_TYPES[types[name]])())
              for name, values in columns.items()]
    return pa.table(arrays, names=list(columns))


def to_pandas(columns: Mapping[str, Sequence[Scalar]], types: Mapping[str, ColumnType]) -> Any:
    """A ``pandas.DataFrame`` of the columns, in pandas' nullable dtypes.

    Raises:
        MissingDependencyError: pandas is not installed (``pip install 'uwlpd[tables]'``).
    """
    pd: Any = require("pandas", "tables")
    data = {name: pd.array(cast_column(values, types[name]), dtype=_PANDAS_TYPES[types[name]])
            for name, values in columns.items()}
    return pd.DataFrame(data, columns=list(columns))


def to_csv(columns: Mapping[str, Sequence[Scalar]], types: Mapping[str, ColumnType]) -> str:
    """CSV text (RFC 4180, header row, ``\\n`` line ends); nulls are empty cells, bools ``true``/``false``."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    names = list(columns)
    writer.writerow(names)
    cast = [cast_column(columns[n], types[n]) for n in names]
    for row in zip(*cast, strict=True):
        writer.writerow(["" if v is None else (_text(v) if isinstance(v, bool) else v) for v in row])
    return buffer.getvalue()


def write_parquet(columns: Mapping[str, Sequence[Scalar]], types: Mapping[str, ColumnType],
                  path: str | os.PathLike[str]) -> None:
    """Write the columns as one Parquet file (via a temporary file beside ``path``, then renamed).

    Raises:
        MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
    """
    write_arrow_parquet(to_arrow(columns, types), path)


def write_arrow_parquet(table: Any, path: str | os.PathLike[str]) -> None:
    """Write a pyarrow table as one Parquet file: to ``<path>.partial``, then renamed into place.

    Raises:
        MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
    """
    pq: Any = require("pyarrow.parquet", "tables")
    out = os.fspath(path)
    partial = f"{out}.partial"
    try:
        pq.write_table(table, partial)
        os.replace(partial, out)
    finally:
        if os.path.exists(partial):
            os.remove(partial)
