"""The trial catalog: one flat row per trial, queried with the expression language.

A row holds every scalar of a trial's TrialMeta: the experimental variables under their own
names (``source``, ``fill``, ``camera_height``, ...), the top-level scalars (``trial_id``,
``domain``, ``calibration_id``, ...), and nested scalars under dotted names
(``quality.onset_frame``, ``provenance.uwlpd_version``, ``color_camera.width``). Lists and
mappings are left out. A field a row does not have is ``None``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import crc32c
import numpy as np

from uwlpd.errors import CorruptDataError
from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta
from uwlpd.store.layout import CATALOG_CRC_ATTR, CATALOG_ROWS_ATTR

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
    """

    def __init__(self, rows: Iterable[Mapping[str, Scalar]]) -> None:
        self.rows: list[Row] = [dict(r) for r in rows]
        names: dict[str, None] = {ID_FIELD: None}
        for row in self.rows:
            names.update(dict.fromkeys(row))
        self.fields: list[str] = list(names)
        self.ids: list[str] = [str(r[ID_FIELD]) for r in self.rows]
        self._columns: dict[str, list[Scalar]] = {
            name: [r.get(name) for r in self.rows] for name in self.fields
        }
        self._cache: dict[str, Any] = {}

    def __len__(self) -> int:
        return len(self.rows)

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
