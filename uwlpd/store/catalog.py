"""The trial catalog: one flat row per trial, queried with the expression language.

A row holds every scalar of a trial's TrialMeta: the experimental variables under their own
names (``source``, ``fill``, ``camera_height``, ...), the top-level scalars (``trial_id``,
``domain``, ``calibration_id``, ...), and nested scalars under dotted names
(``quality.onset_frame``, ``provenance.uwlpd_version``, ``color_camera.width``). Lists and
mappings are left out. A field a row does not have is ``None``.
"""

from __future__ import annotations

import functools
import os
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import crc32c
import numpy as np
from pydantic import BaseModel

from uwlpd.errors import CorruptDataError
from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta
from uwlpd.store import tables
from uwlpd.store.layout import CATALOG_CRC_ATTR, CATALOG_ROWS_ATTR
from uwlpd.store.tables import ColumnType, column_type

Scalar = str | int | float | bool | None
Row = dict[str, Scalar]

ID_FIELD = "trial_id"


def flatten_meta(meta: RobotTrialMeta | SimTrialMeta | Mapping[str, Any]) -> Row:
    """Flatten TrialMeta (a model or its JSON dict) into one catalog row."""
    data = meta.model_dump(mode="json") if not isinstance(meta, Mapping) else dict(meta)
    row: Row = {}
    for key, value in data.items():
        if key == "variables" and isinstance(value, Mapping):
            for name, var in value.items():
                if _is_scalar(var):
                    row[name] = var
        elif isinstance(value, Mapping):
            for name, sub in value.items():
                if _is_scalar(sub):
                    row[f"{key}.{name}"] = sub
        elif _is_scalar(value):
            row[key] = value
    return row


def declared_types() -> dict[str, ColumnType]:
    """Field name -> table type of every catalog field the TrialMeta models declare (both domains),
    flattened as by :func:`flatten_meta`; fields of values outside the models take their type from
    the values."""
    families: dict[str, set[str]] = {}
    for model in (RobotTrialMeta, SimTrialMeta):
        for key, info in model.model_fields.items():
            nested = _model_of(info.annotation)
            if nested is None:
                families.setdefault(key, set()).update(_families(info.annotation))
                continue
            for name, sub in nested.model_fields.items():
                if _model_of(sub.annotation) is None:
                    field = name if key == "variables" else f"{key}.{name}"
                    families.setdefault(field, set()).update(_families(sub.annotation))
    return {name: _type_of_families(found) for name, found in families.items() if found}


@functools.cache
def _declared_types() -> dict[str, ColumnType]:
    return declared_types()


_FITS = {"bool": {"bool"}, "int": {"int"}, "float": {"int", "float"}, "str": {"bool", "int", "float", "str"}}


def _column_type(name: str, values: Sequence[Scalar]) -> ColumnType:
    """The declared type of a field where its values fit it, else the type of the values."""
    declared = _declared_types().get(name)
    if declared is not None and {tables.family(v) for v in values if v is not None} <= _FITS[declared]:
        return declared
    return column_type(values)


def _model_of(annotation: Any) -> type[BaseModel] | None:
    for arg in (annotation, *typing.get_args(annotation)):
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg
    return None


def _families(annotation: Any) -> set[str]:
    if annotation is type(None):
        return set()
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return {tables.family(v) for v in typing.get_args(annotation)}
    if origin is typing.Annotated:
        return _families(typing.get_args(annotation)[0])
    if origin in (list, dict):  # not a catalog field
        return set()
    args = typing.get_args(annotation)
    if args and not isinstance(annotation, type):
        return set().union(*(_families(a) for a in args))
    return {tables.family(annotation())} if annotation in (bool, int, float, str) else {"str"}


def _type_of_families(found: set[str]) -> ColumnType:
    if found in ({"bool"}, {"int"}):
        return "bool" if found == {"bool"} else "int"
    return "float" if found <= {"int", "float"} else "str"


def catalog_attrs(rows: list[Row] | list[dict[str, Any]]) -> dict[str, Any]:
    """The catalog group's attributes: ``rows`` and their crc32c (format 1.3)."""
    from uwlpd.store.commit import canonical_json

    return {CATALOG_ROWS_ATTR: rows, CATALOG_CRC_ATTR: int(crc32c.crc32c(canonical_json(rows)))}


def catalog_rows(attrs: Mapping[str, Any], where: str) -> list[dict[str, Any]] | None:
    """The rows of the catalog attributes; ``None`` when there are none (missing or malformed).

    Raises:
        CorruptDataError: the rows do not match their crc32c.
    """
    from uwlpd.store.commit import canonical_json

    rows = attrs.get(CATALOG_ROWS_ATTR)
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return None
    stored = attrs.get(CATALOG_CRC_ATTR)
    if stored is not None and stored != int(crc32c.crc32c(canonical_json(rows))):
        raise CorruptDataError(f"{where}: the catalog's rows do not match their crc32c (damaged or edited); "
                               "it is rebuilt from the trials' metadata by the next writer")
    return list(rows)


def _is_scalar(value: object) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


class Catalog:
    """An in-memory, column-oriented table of trial rows.

    Args:
        rows: one mapping per trial; each must have ``trial_id``.
        fields: the columns, in order (default: every field of the rows, ``trial_id`` first).
        types: the table type of each column (default: from the rows' values; see
            :mod:`uwlpd.store.tables`).
    """

    def __init__(self, rows: Iterable[Mapping[str, Scalar]], fields: Sequence[str] | None = None,
                 types: Mapping[str, ColumnType] | None = None) -> None:
        self.rows: list[Row] = [dict(r) for r in rows]
        names: dict[str, None] = {ID_FIELD: None}
        if fields is not None:
            names.update(dict.fromkeys(fields))
        for row in self.rows:
            names.update(dict.fromkeys(row))
        self.fields: list[str] = list(names)
        self.ids: list[str] = [str(r[ID_FIELD]) for r in self.rows]
        self._columns: dict[str, list[Scalar]] = {
            name: [r.get(name) for r in self.rows] for name in self.fields
        }
        self._cache: dict[str, Any] = {}
        self._given_types = dict(types or {})
        self._types: dict[str, ColumnType] | None = None

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def types(self) -> dict[str, ColumnType]:
        """Field name -> its table type (``bool``, ``int``, ``float`` or ``str``), over all rows."""
        if self._types is None:
            self._types = {name: self._given_types.get(name) or _column_type(name, self._columns[name])
                           for name in self.fields}
        return self._types

    def column(self, name: str) -> list[Scalar]:
        """All values of one field, in row order (``None`` where a row lacks it)."""
        return self._columns[name]

    @property
    def columns(self) -> Mapping[str, Sequence[Scalar]]:
        """Field name -> values in row order."""
        return self._columns

    def mask(self, expression: str) -> np.ndarray:
        """Boolean mask (len(self),) of the rows that satisfy ``expression``."""
        from uwlpd.store.query import compile_query

        query = compile_query(expression, self.fields)
        return query.evaluate(self._columns, len(self.rows), self._cache)

    def query(self, expression: str) -> list[str]:
        """Trial ids of the rows that satisfy ``expression``, in catalog order."""
        mask = self.mask(expression)
        return [self.ids[i] for i in np.flatnonzero(mask)]

    def select(self, expression: str) -> list[Row]:
        """The rows that satisfy ``expression``."""
        mask = self.mask(expression)
        return [self.rows[i] for i in np.flatnonzero(mask)]

    def subset(self, expression: str) -> Catalog:
        """The rows that satisfy ``expression`` as a catalog with this one's columns and types."""
        return Catalog(self.select(expression), fields=self.fields, types=self.types)

    def to_arrow(self) -> Any:
        """The catalog as a ``pyarrow.Table``: one column per field, typed as in :mod:`uwlpd.store.tables`.

        Raises:
            MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
        """
        return tables.to_arrow(self._columns, self.types)

    def to_pandas(self) -> Any:
        """The catalog as a ``pandas.DataFrame`` in pandas' nullable dtypes (``<NA>`` for missing).

        Raises:
            MissingDependencyError: pandas is not installed (``pip install 'uwlpd[tables]'``).
        """
        return tables.to_pandas(self._columns, self.types)

    def to_csv(self) -> str:
        """The catalog as CSV text: a header row, then one row per trial; missing values are empty."""
        return tables.to_csv(self._columns, self.types)

    def to_parquet(self, path: str | os.PathLike[str]) -> None:
        """Write the catalog as one Parquet file (the :meth:`to_arrow` table).

        Raises:
            MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
        """
        tables.write_parquet(self._columns, self.types, path)
