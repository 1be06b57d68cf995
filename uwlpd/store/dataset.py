"""Reading datasets: ``open_dataset`` and the lazy :class:`Dataset` / :class:`Trial` views."""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Iterator, Mapping
from functools import cached_property
from types import TracebackType
from typing import Any

import numpy as np

from uwlpd.errors import (
    CalibrationNotFoundError,
    CorruptDataError,
    LayoutError,
    NoTemperatureError,
    ReadOnlyError,
    TrialNotFoundError,
)
from uwlpd.meta.base import drop_unknown, validate_model
from uwlpd.meta.calibration import Calibration, CalibrationMeta
from uwlpd.meta.color_codec import ColorCodec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta, parse_trial_meta
from uwlpd.meta.version import is_newer_minor
from uwlpd.progress import Progress
from uwlpd.store import layout
from uwlpd.store.backend import ArrayHandle, Backend
from uwlpd.store.catalog import Catalog, catalog_rows, flatten_meta
from uwlpd.store.checks import array_problems
from uwlpd.store.frame_table import FrameSelection, FrameTable, build_frame_table
from uwlpd.store.frames import trial_frame_index
from uwlpd.store.opening import format_version, open_backend, read_color_codec, read_info
from uwlpd.store.writer import DatasetWriter

AnyMeta = RobotTrialMeta | SimTrialMeta


class LazyArray:
    """A stored array; indexing reads only what is asked for (``trial.color[10:20]``).

    Attributes:
        name: array path within its trial, e.g. ``"labels/liquid"``.
        owner: the trial or calibration id, for messages.
    """

    def __init__(self, handle: ArrayHandle, name: str, owner: str) -> None:
        self._handle = handle
        self.name = name
        self.owner = owner

    @property
    def shape(self) -> tuple[int, ...]:
        return self._handle.shape

    @property
    def dtype(self) -> np.dtype[Any]:
        return self._handle.dtype

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @cached_property
    def attrs(self) -> dict[str, Any]:
        """The array's attributes (``units``, ``scale_factor``, ...)."""
        return self._handle.attrs

    @property
    def handle(self) -> ArrayHandle:
        """The backend's array."""
        return self._handle

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        return self._handle[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        data = self._handle[...]
        return data.astype(dtype) if dtype is not None else data

    def __repr__(self) -> str:
        return f"<LazyArray {self.owner}/{self.name} shape={self.shape} dtype={self.dtype}>"


class _Namespace(Mapping[str, LazyArray]):
    """``trial.labels.liquid`` and ``trial.labels["liquid"]``."""

    def __init__(self, arrays: dict[str, LazyArray]) -> None:
        self._arrays = arrays

    def __getitem__(self, key: str) -> LazyArray:
        return self._arrays[key]

    def __getattr__(self, key: str) -> LazyArray:
        try:
            return self._arrays[key]
        except KeyError:
            raise AttributeError(key) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._arrays)

    def __len__(self) -> int:
        return len(self._arrays)


class Trial:
    """One complete trial: metadata and lazy arrays.

    Raises:
        LayoutError: on construction, if an array is missing or has the wrong dtype or shape.
    """

    def __init__(self, trial_id: str, attrs: dict[str, Any], handles: dict[str, ArrayHandle],
                 meta: AnyMeta) -> None:
        self.id = trial_id
        self.attrs = attrs
        self.meta = meta
        problems = array_problems(trial_id, meta.domain, handles)
        if problems:
            raise LayoutError("\n".join(problems))
        self.arrays: dict[str, LazyArray] = {
            name: LazyArray(h, name, trial_id) for name, h in sorted(handles.items())
        }
        self.labels = _Namespace({
            name.split("/", 1)[1]: a for name, a in self.arrays.items() if name.startswith("labels/")
        })

    def __getitem__(self, name: str) -> LazyArray:
        try:
            return self.arrays[name]
        except KeyError:
            raise LayoutError(
                f"trial {self.id!r} has no array {name!r}; it has: {', '.join(self.arrays)}"
            ) from None

    def __len__(self) -> int:
        return len(self.arrays["color"])

    @property
    def domain(self) -> str:
        return self.meta.domain

    @property
    def time_ns(self) -> LazyArray:
        return self["time_ns"]

    @property
    def color(self) -> LazyArray:
        return self["color"]

    @property
    def depth(self) -> LazyArray:
        return self["depth"]

    @property
    def thermal(self) -> LazyArray:
        return self["thermal"]

    @property
    def thermal_radiometry(self) -> ThermalRadiometry:
        """How the thermal counts map to temperature, from the thermal array's CF attributes
        (centikelvin where they say nothing: trials written before profiles were recorded)."""
        return layout.radiometry_of_attrs(self.thermal.attrs, f"trial {self.id!r} array 'thermal'")

    def thermal_c(self, frames: Any = slice(None)) -> np.ndarray:
        """Thermal frames in degrees Celsius (float32): ``counts * scale_factor + add_offset``.

        Raises:
            NoTemperatureError: the trial's radiometry is ``relative`` (``trial.thermal[frames]``
                gives the raw counts).
        """
        radiometry = self.thermal_radiometry
        if not radiometry.has_temperature:
            raise NoTemperatureError(
                f"trial {self.id!r}: the thermal radiometry is relative (counts with no temperature scale), so "
                "there is no temperature; read the raw counts with trial.thermal[frames]"
            )
        return radiometry.celsius(self.thermal[frames])

    def to_xarray(self, decode: bool = True) -> Any:
        """The trial as a lazily read :class:`xarray.Dataset` (needs ``pip install 'uwlpd[xarray]'``).

        Dimensions ``frame, y, x`` (+ ``channel``) for color-space arrays and ``frame, thermal_y,
        thermal_x`` for raw thermal, ``time_ns`` the time coordinate; labels and ``cache/`` arrays are
        variables by their leaf name (``liquid``, ``valid``, ``frame_index``). With ``decode`` (CF
        decoding): thermal in deg C (float64; relative radiometry stays counts) and ``time_ns`` as
        exact ``datetime64[ns]``; without it, the stored values and attributes.

        Raises:
            MissingDependencyError: xarray is not installed.
        """
        from uwlpd.store.xarray_view import trial_dataset

        return trial_dataset(self, decode=decode)

    def __repr__(self) -> str:
        return f"<Trial {self.id} {self.domain} frames={len(self)}>"


def _stored_calibration(meta: CalibrationMeta, arrays: dict[str, ArrayHandle]) -> Calibration:
    """A stored calibration: its metadata and corner sets."""
    missing = [n for n in layout.CALIBRATION_ARRAYS if n not in arrays]
    if missing:
        raise LayoutError(f"calibration {meta.calibration_id!r}: array(s) missing: {', '.join(missing)}")
    return Calibration(meta, np.asarray(arrays["points_color"][...]), np.asarray(arrays["points_thermal"][...]))


def _check_committed_arrays(backend: Backend, path: str, where: str, handles: Mapping[str, ArrayHandle]) -> None:
    """Raise :class:`CorruptDataError` if an array the group was committed with is gone."""
    listed = (backend.commit_record(path) or {}).get("arrays")
    missing = sorted(set(listed) - set(handles)) if isinstance(listed, dict) else []
    if missing:
        raise CorruptDataError(
            f"{where}: array(s) {', '.join(repr(m) for m in missing)} were committed but are missing "
            f"({backend.metadata_location(path)}); restore the files or re-write it"
        )


class _TrialsView(Mapping[str, Trial]):
    def __init__(self, dataset: Dataset) -> None:
        self._ds = dataset

    def __getitem__(self, trial_id: str) -> Trial:
        return self._ds.trial(trial_id)

    def __iter__(self) -> Iterator[str]:
        return iter(self._ds.trial_ids)

    def __len__(self) -> int:
        return len(self._ds.trial_ids)

    def __contains__(self, trial_id: object) -> bool:
        return trial_id in self._ds.trial_id_set


class _CalibrationsView(Mapping[str, Calibration]):
    def __init__(self, dataset: Dataset) -> None:
        self._ds = dataset

    def __getitem__(self, calibration_id: str) -> Calibration:
        return self._ds.calibration(calibration_id)

    def __iter__(self) -> Iterator[str]:
        return iter(self._ds.calibration_ids)

    def __len__(self) -> int:
        return len(self._ds.calibration_ids)


class Dataset:
    """An opened dataset, read-only. Use :func:`open_dataset`; to write, :class:`DatasetWriter`.

    Attributes:
        url: where it is. format: ``"zarr"`` or ``"hdf5"``. info: its DatasetInfo.
        format_version: ``(major, minor)`` of the stored format.
        color_codec: how its color is stored (``lossless``, ``jpeg:95``, ...; format 1.4).
    """

    def __init__(self, backend: Backend) -> None:
        self.backend = backend
        self.url = backend.url
        self.format = backend.name
        self.mode = "r"
        self.info: DatasetInfo = read_info(backend)
        self.format_version = format_version(backend)
        self.color_codec: ColorCodec = read_color_codec(backend)

    # -- context ----------------------------------------------------------------------

    def __enter__(self) -> Dataset:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Release the store."""
        self.backend.close()

    # -- trials -----------------------------------------------------------------------

    @cached_property
    def trial_ids(self) -> list[str]:
        """Ids of the complete trials, sorted."""
        return self.backend.complete_children(layout.TRIALS)

    @cached_property
    def trial_id_set(self) -> frozenset[str]:
        return frozenset(self.trial_ids)

    @property
    def trials(self) -> Mapping[str, Trial]:
        """Trial id -> :class:`Trial` (opened on access)."""
        return _TrialsView(self)

    def _raw_attrs(self, trial_id: str) -> dict[str, Any]:
        return self.backend.group_attrs(layout.trial_path(trial_id)) or {}

    def trial_meta(self, trial_id: str) -> AnyMeta:
        """The TrialMeta of one trial."""
        attrs = self._trial_attrs(trial_id)
        return self._parse_meta(trial_id, attrs)

    def _trial_attrs(self, trial_id: str) -> dict[str, Any]:
        if trial_id not in self.trial_id_set:
            if trial_id in self.backend.stray_children(layout.TRIALS):
                raise CorruptDataError(f"trial {trial_id!r}: its metadata "
                                       f"{self.backend.metadata_location(layout.trial_path(trial_id))} is missing; "
                                       "restore the file or re-write the trial")
            raise TrialNotFoundError(f"no trial {trial_id!r} in {self.url}")
        return self._raw_attrs(trial_id)

    def _parse_meta(self, trial_id: str, attrs: dict[str, Any]) -> AnyMeta:
        data = layout.meta_attrs(attrs)
        if is_newer_minor(self.format_version):
            model = SimTrialMeta if data.get("domain") == "sim" else RobotTrialMeta
            data = drop_unknown(model, data)
        meta = parse_trial_meta(data, self.info.vocabulary)
        if meta.trial_id != trial_id:
            raise CorruptDataError(f"trial {trial_id!r}: its metadata "
                                   f"({self.backend.metadata_location(layout.trial_path(trial_id))}) says trial_id "
                                   f"{meta.trial_id!r}: the file was replaced or moved")
        return meta

    def trial(self, trial_id: str) -> Trial:
        """Open one trial (its metadata and array headers; no frames are read)."""
        attrs = self._trial_attrs(trial_id)
        meta = self._parse_meta(trial_id, attrs)
        path = layout.trial_path(trial_id)
        handles = self.backend.arrays(path)
        _check_committed_arrays(self.backend, path, f"trial {trial_id!r}", handles)
        return Trial(trial_id, attrs, handles, meta)

    # -- calibrations -----------------------------------------------------------------

    @cached_property
    def calibration_ids(self) -> list[str]:
        """Ids of the calibrations, sorted."""
        return [n for n in self.backend.children(layout.CALIBRATIONS) if not layout.is_hidden(n)]

    @property
    def calibrations(self) -> Mapping[str, Calibration]:
        """Calibration id -> :class:`Calibration`."""
        return _CalibrationsView(self)

    def calibration(self, calibration_id: str) -> Calibration:
        """One calibration."""
        if calibration_id not in self.calibration_ids:
            raise CalibrationNotFoundError(f"no calibration {calibration_id!r} in {self.url}")
        path = layout.calibration_path(calibration_id)
        attrs = layout.meta_attrs(self.backend.group_attrs(path) or {})
        if is_newer_minor(self.format_version):
            attrs = drop_unknown(CalibrationMeta, attrs)
        meta = validate_model(CalibrationMeta, attrs, f"CalibrationMeta of {calibration_id!r}")
        handles = self.backend.arrays(path)
        _check_committed_arrays(self.backend, path, f"calibration {calibration_id!r}", handles)
        return _stored_calibration(meta, handles)

    # -- catalog and queries ------------------------------------------------------------

    @cached_property
    def catalog(self) -> Catalog:
        """The trial catalog; rebuilt from trial attrs when missing or stale."""
        rows = self._stored_rows()
        if rows is None:
            return self.rebuild_catalog()
        by_id = {r["trial_id"]: r for r in rows}
        return Catalog(by_id[t] for t in self.trial_ids)

    def _stored_rows(self) -> list[dict[str, Any]] | None:
        """The stored catalog rows if they are intact and list exactly the complete trials, else
        ``None`` (a damaged catalog is not used: the catalog is rebuilt from the trials)."""
        try:
            rows = catalog_rows(self.backend.group_attrs(layout.CATALOG) or {},
                                self.backend.metadata_location(layout.CATALOG))
        except CorruptDataError:
            return None
        if rows is None:
            return None
        return rows if sorted(str(r.get("trial_id")) for r in rows) == self.trial_ids else None

    def catalog_is_current(self) -> bool:
        """Whether the stored catalog lists exactly the complete trials."""
        return self._stored_rows() is not None

    def rebuild_catalog(self) -> Catalog:
        """The catalog built from every trial's attrs (used, not stored: to store it, use
        :meth:`DatasetWriter.rebuild_catalog`)."""
        rows = [flatten_meta(self.trial_meta(t)) for t in self.trial_ids]
        catalog = Catalog(rows)
        self.__dict__["catalog"] = catalog
        return catalog

    def query(self, expression: str) -> list[str]:
        """Ids of the trials matching ``expression`` (DESIGN.md query language)."""
        return self.catalog.query(expression)

    @cached_property
    def frames(self) -> FrameTable:
        """Every frame of the complete trials, in catalog order: the frame index joined with the
        catalog (:mod:`uwlpd.store.frame_table`). Built on first use from the trials' stored frame
        indexes; a trial written before format 1.4 gets its index computed from its labels."""
        return self.frame_table()

    def frame_table(self, progress: Progress | None = None) -> FrameTable:
        """Build the frame table (``progress`` gets a ``"frame index"`` task, one event per trial read);
        :attr:`frames` keeps it."""
        def index_of(trial_id: str) -> tuple[np.ndarray, bool]:
            trial = self.trial(trial_id)
            return trial_frame_index(trial.meta, trial.arrays)

        table = build_frame_table(self.catalog, index_of, progress)
        self.__dict__["frames"] = table
        return table

    def query_frames(self, expression: str) -> FrameSelection:
        """The frames matching ``expression`` over frame fields and trial variables, e.g.
        ``liquid_px > 1000 and source == "mug"`` (docs/query.md); ``.pairs()`` gives
        ``(trial_id, frame)``, ``.to_arrow()`` and friends a table."""
        return self.frames.query(expression)

    def counts(self) -> dict[str, dict[str, dict[str, int]]]:
        """Per domain, per experimental variable, how many trials have each value."""
        from uwlpd.meta.trial import variable_names

        out: dict[str, dict[str, dict[str, int]]] = {}
        domains = self.catalog.column("domain") if "domain" in self.catalog.fields else []
        for domain in ("robot", "sim"):
            rows = [r for r, d in zip(self.catalog.rows, domains, strict=True) if d == domain]
            if not rows:
                continue
            per_variable: dict[str, dict[str, int]] = {}
            for name in variable_names(domain):
                counter = Counter(r[name] for r in rows if r.get(name) is not None)
                if counter:
                    per_variable[name] = {
                        str(k): c for k, c in sorted(counter.items(), key=lambda kv: (str(type(kv[0])), kv[0]))
                    }
            out[domain] = per_variable
        return out

    def __repr__(self) -> str:
        return f"<Dataset {self.url} {self.format} trials={len(self.trial_ids)}>"


def open_dataset(url: str | os.PathLike[str], mode: str = "r", *, format: str | None = None,
                 storage_options: Mapping[str, Any] | None = None) -> Dataset:
    """Open a dataset (Zarr directory, fsspec URL or HDF5 file) for reading.

    A :class:`Dataset` only reads. To write, open a :class:`DatasetWriter`
    (``DatasetWriter.open(url)``, or :func:`create_dataset` for a new dataset).

    Args:
        url: path or URL.
        mode: ``"r"``, the only mode.
        format: ``"zarr"`` or ``"hdf5"``; detected from suffix and content when omitted.
        storage_options: keyword arguments of the URL's fsspec file system (credentials,
            ``endpoint_url``, ...); never logged or stored (:mod:`uwlpd.store.remote`).

    Raises:
        DatasetNotFoundError, NotADatasetError, FormatVersionError, MetadataError.
        StorageAccessError: the store refused access or could not be reached (names the URL).
        ReadOnlyError: a mode other than ``"r"`` was asked for.
    """
    if mode != "r":
        raise ReadOnlyError(f"open_dataset({os.fspath(url)!r}, mode={mode!r}): datasets are opened for reading "
                            "only; to write, use uwlpd.DatasetWriter.open(url) (create_dataset for a new one)")
    backend = open_backend(os.fspath(url), read_only=True, format=format,
                           storage_options=dict(storage_options or {}))
    try:
        return Dataset(backend)
    except BaseException:
        backend.close()
        raise


def create_dataset(
    url: str | os.PathLike[str], info: DatasetInfo | Mapping[str, Any], *,
    format: str | None = None, overwrite: bool = False, storage_options: Mapping[str, Any] | None = None,
) -> DatasetWriter:
    """Create a new dataset and return its writer (use it as a context manager).

    ``storage_options``: as for :func:`open_dataset`."""
    return DatasetWriter.create(url, info, format=format, overwrite=overwrite, storage_options=storage_options)
