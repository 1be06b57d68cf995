"""The frame table: every frame of a dataset, its frame-index fields joined with its trial's row.

:attr:`Dataset.frames <uwlpd.store.Dataset.frames>` builds it from the trials' stored frame
indexes (:mod:`uwlpd.store.frames`; computed from the labels for trials written before format
1.4) in catalog order; :meth:`FrameTable.query` selects frames with the catalog's expression
language over the frame fields (:data:`FRAME_FIELDS`) and every catalog field, e.g.
``liquid_px > 1000 and source == "mug"``.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Final

import numpy as np

from uwlpd.errors import LayoutError, require
from uwlpd.progress import Progress, ProgressTask
from uwlpd.store import layout
from uwlpd.store.catalog import Catalog
from uwlpd.store.frame_query import FrameColumn, FrameEvaluator, Mask
from uwlpd.store.query import compile_query
from uwlpd.store.query_syntax import Expr
from uwlpd.store.tables import ColumnType, write_arrow_parquet

FRAME_FIELDS: Final[dict[str, ColumnType]] = {
    "frame": "int", "time_ns": "int", "liquid_px": "int", "valid_px": "int", "onset": "bool",
    "depth_residual_ns": "int", "thermal_residual_ns": "int", "dropped_before": "bool", "dropped_after": "bool",
}
"""Frame field -> its table type; ``frame`` is the frame's number in its trial, the others are the
frame index's columns (:mod:`uwlpd.store.frames`). A catalog field of the same name is hidden."""

NULLABLE: Final = frozenset({"valid_px", "depth_residual_ns", "thermal_residual_ns"})
"""Frame fields that may be null (stored as -1)."""

OUTPUT_COLUMNS: Final = ("trial_id", *FRAME_FIELDS)
"""Columns of a frame table written out: the trial id, then the frame fields."""

class FrameTable:
    """Every frame of a set of trials, in catalog order, with the trials' catalog rows.

    Args:
        catalog: one row per trial.
        counts: (n_trials,) frames of each catalog row's trial, in catalog order.
        columns: each column of :data:`~uwlpd.store.layout.FRAME_INDEX_COLUMNS` over all frames,
            (sum(counts),) int64 (-1: null in the nullable fields).
        computed: ids of the trials whose index was computed from their labels (not stored).
    """

    def __init__(self, catalog: Catalog, counts: Sequence[int] | np.ndarray,
                 columns: Mapping[str, np.ndarray], computed: Sequence[str] = ()) -> None:
        self.catalog = catalog
        self.counts = np.asarray(counts, dtype=np.int64)
        self.starts = np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)
        self.n_frames = int(self.starts[-1])
        self.computed = list(computed)
        self.trial_index = np.repeat(np.arange(len(self.counts), dtype=np.int64), self.counts)
        frame = np.arange(self.n_frames, dtype=np.int64) - self.starts[:-1][self.trial_index]
        self._columns: dict[str, FrameColumn] = {"frame": FrameColumn(_narrow(frame))}
        for name in layout.FRAME_INDEX_COLUMNS:
            values = np.ascontiguousarray(columns[name], dtype=np.int64)
            if len(values) != self.n_frames:
                raise LayoutError(f"frame column {name!r} has {len(values)} values for {self.n_frames} frames")
            if FRAME_FIELDS[name] == "bool":
                self._columns[name] = FrameColumn(values != 0)
            else:
                null = values == layout.FRAME_INDEX_NULL if name in NULLABLE else None
                self._columns[name] = FrameColumn(_narrow(values), null if null is not None and null.any() else None)
        self.fields = list(FRAME_FIELDS) + [f for f in catalog.fields if f not in FRAME_FIELDS]

    def __len__(self) -> int:
        return self.n_frames

    def column(self, name: str) -> FrameColumn:
        """One frame field over all frames."""
        return self._columns[name]

    def _trial_mask(self, expr: Expr) -> Mask:
        return self.catalog.evaluate(expr)

    def _expand(self, trial_mask: Mask) -> Mask:
        return np.repeat(trial_mask, self.counts)

    def mask(self, expression: str) -> Mask:
        """(len(self),) bool: the frames that satisfy ``expression``.

        Raises:
            QuerySyntaxError: not an expression. UnknownFieldError: a field is neither a frame
                field nor a catalog field (the message lists both).
        """
        query = compile_query(expression, self.fields)
        evaluator = FrameEvaluator(self._columns, self.n_frames, self._trial_mask, self._expand)
        return np.asarray(evaluator.evaluate(query.expr), dtype=bool).reshape(self.n_frames)

    def query(self, expression: str) -> FrameSelection:
        """The frames that satisfy ``expression``, in table order."""
        return FrameSelection(self, np.flatnonzero(self.mask(expression)))

    def all(self) -> FrameSelection:
        """Every frame."""
        return FrameSelection(self, np.arange(self.n_frames))


def _narrow(values: np.ndarray) -> np.ndarray:
    """int64 values as int32 where they all fit (pixel counts, frame numbers): comparisons read
    half the memory."""
    limits = np.iinfo(np.int32)
    if values.size == 0 or (int(values.min()) >= limits.min and int(values.max()) <= limits.max):
        return values.astype(np.int32)
    return values


class FrameSelection:
    """Frames of a :class:`FrameTable` (a query's answer): ``(trial_id, frame)`` pairs and a table.

    Attributes:
        table: the frame table.
        rows: (n,) positions of the frames in the table.
    """

    def __init__(self, table: FrameTable, rows: np.ndarray) -> None:
        self.table = table
        self.rows = np.asarray(rows, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def frames(self) -> np.ndarray:
        """(n,) int64 frame numbers, each in its trial."""
        return self.table.column("frame").values[self.rows]

    @property
    def trial_ids(self) -> list[str]:
        """The trial id of each selected frame."""
        ids = self.table.catalog.ids
        return [ids[i] for i in self.table.trial_index[self.rows].tolist()]

    def pairs(self) -> list[tuple[str, int]]:
        """``(trial_id, frame)`` of each selected frame."""
        return list(zip(self.trial_ids, self.frames.tolist(), strict=True))

    def __iter__(self) -> Iterator[tuple[str, int]]:
        return iter(self.pairs())

    def values(self, name: str) -> list[int | bool | None]:
        """The values of one frame field (``None`` where null)."""
        column = self.table.column(name)
        values: list[Any] = column.values[self.rows].tolist()
        if column.null is not None:
            for i in np.flatnonzero(column.null[self.rows]).tolist():
                values[i] = None
        return values

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per frame: :data:`OUTPUT_COLUMNS` (what ``--format json`` prints)."""
        columns = {"trial_id": self.trial_ids, **{name: self.values(name) for name in FRAME_FIELDS}}
        return [dict(zip(columns, row, strict=True)) for row in zip(*columns.values(), strict=True)]

    def to_csv(self) -> str:
        """CSV text: a header of :data:`OUTPUT_COLUMNS`, one row per frame; nulls are empty, bools
        ``true``/``false``."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(OUTPUT_COLUMNS)
        columns = [self.trial_ids, *(self.values(name) for name in FRAME_FIELDS)]
        for row in zip(*columns, strict=True):
            writer.writerow(["" if v is None else ("true" if v else "false") if isinstance(v, bool) else v
                             for v in row])
        return buffer.getvalue()

    def to_arrow(self) -> Any:
        """A ``pyarrow.Table`` of :data:`OUTPUT_COLUMNS` (int64 and bool columns, nulls as nulls).

        Raises:
            MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
        """
        pa: Any = require("pyarrow", "tables")
        ids = pa.array(self.table.catalog.ids, type=pa.string()).take(pa.array(self.table.trial_index[self.rows]))
        arrays = [ids]
        types = {"int": pa.int64(), "bool": pa.bool_()}
        for name, kind in FRAME_FIELDS.items():
            column = self.table.column(name)
            null = column.null[self.rows] if column.null is not None else None
            arrays.append(pa.array(column.values[self.rows], type=types[kind], mask=null))
        return pa.table(arrays, names=list(OUTPUT_COLUMNS))

    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` of :data:`OUTPUT_COLUMNS` in pandas' nullable dtypes.

        Raises:
            MissingDependencyError: pandas or pyarrow is not installed (``pip install 'uwlpd[tables]'``).
        """
        pd: Any = require("pandas", "tables")
        pa: Any = require("pyarrow", "tables")
        types = {pa.int64(): pd.Int64Dtype(), pa.bool_(): pd.BooleanDtype(), pa.string(): pd.StringDtype()}
        return self.to_arrow().to_pandas(types_mapper=types.get)

    def to_parquet(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_arrow` as one Parquet file (under a temporary name, then renamed).

        Raises:
            MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
        """
        write_arrow_parquet(self.to_arrow(), path)


def build_frame_table(catalog: Catalog, index_of: Callable[[str], tuple[np.ndarray, bool]],
                      progress: Progress | None = None) -> FrameTable:
    """The frame table of the catalog's trials.

    Args:
        catalog: the trials, in order.
        index_of: trial id -> its (T, 8) frame index and whether it was stored.
        progress: gets a ``"frame index"`` task in trials, each event naming the trial whose
            index was just read.
    """
    blocks, computed = [], []
    counter = ProgressTask(progress, "frame index", len(catalog.ids), "trial")
    for trial_id in catalog.ids:
        values, stored = index_of(trial_id)
        blocks.append(values)
        if not stored:
            computed.append(trial_id)
        counter.advance(item=trial_id)
    width = len(layout.FRAME_INDEX_COLUMNS)
    index = np.concatenate(blocks) if blocks else np.zeros((0, width), dtype=np.int64)
    columns = {name: index[:, i] for i, name in enumerate(layout.FRAME_INDEX_COLUMNS)}
    return FrameTable(catalog, [len(b) for b in blocks], columns, computed)
