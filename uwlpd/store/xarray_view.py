"""A trial as an :class:`xarray.Dataset` (:meth:`uwlpd.store.dataset.Trial.to_xarray`).

The variables read lazily through the trial's arrays (so both backends and every format 1.x
version work, with the dimension names and CF attributes of format 1.4 whatever the trial was
written with). Needs ``xarray``: ``pip install 'uwlpd[xarray]'``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uwlpd.errors import require
from uwlpd.store import layout


def variable_name(array_name: str, taken: set[str]) -> str:
    """The variable of a stored array: ``labels/liquid`` is ``liquid``, ``cache/flow`` is ``flow``;
    a leaf name another array already has keeps its group (``labels_liquid``).

    >>> variable_name("labels/valid", {"color"})
    'valid'
    """
    leaf = array_name.rsplit("/", 1)[-1]
    return array_name.replace("/", "_") if leaf in taken else leaf


def dimension_names(array_name: str, ndim: int) -> tuple[str, ...]:
    """The dimension names of a trial's array (those the writer gives it, format 1.4)."""
    spec = layout.TRIAL_ARRAYS.get(array_name)
    if spec is not None and len(spec.dims) == ndim:
        return spec.dimension_names()
    leaf = array_name.rsplit("/", 1)[-1]
    return ("frame", *(f"{leaf}_{i}" for i in range(1, ndim)))


def basic_shape(key: tuple[Any, ...], shape: tuple[int, ...]) -> tuple[int, ...]:
    """The shape numpy gives ``array[key]`` for a basic key of integers and slices.

    >>> basic_shape((0, slice(2, None)), (4, 5, 6))
    (3, 6)
    """
    out = [len(range(*k.indices(n))) for k, n in zip(key, shape, strict=False) if isinstance(k, slice)]
    return (*out, *shape[len(key):])


def cf_attrs(array_name: str, attrs: Mapping[str, Any], radiometry: Any) -> dict[str, Any]:
    """The array's attributes with the CF ones of format 1.4 (trials of older versions lack some)."""
    spec = layout.TRIAL_ARRAYS.get(array_name)
    out = {**(spec.default_attrs() if spec is not None else {}), **attrs}
    if array_name == "time_ns":
        out.update(units=layout.TIME_UNITS, standard_name="time", calendar="proleptic_gregorian")
    if array_name == "thermal" and radiometry.has_temperature:
        scale, offset = radiometry.cf_scale_offset()
        out.update(units="degC", scale_factor=scale, add_offset=offset)
    return out


def trial_dataset(trial: Any, decode: bool = True) -> Any:
    """The trial as an :class:`xarray.Dataset` (see :meth:`Trial.to_xarray`)."""
    xr: Any = require("xarray", "xarray")
    from xarray.backends import BackendArray
    from xarray.core import indexing

    class _Lazy(BackendArray):
        def __init__(self, array: Any) -> None:
            self.array, self.shape, self.dtype = array, tuple(array.shape), np.dtype(array.dtype)

        def __getitem__(self, key: Any) -> Any:
            return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._read)

        def _read(self, key: tuple[Any, ...]) -> np.ndarray:
            return np.asarray(self.array[key]).reshape(basic_shape(key, self.shape))

    radiometry = trial.thermal_radiometry if "thermal" in trial.arrays else None
    variables: dict[str, Any] = {}
    for name, array in trial.arrays.items():
        attrs = cf_attrs(name, array.attrs, radiometry)
        data = indexing.LazilyIndexedArray(_Lazy(array))
        variables[variable_name(name, set(variables))] = xr.Variable(dimension_names(name, array.ndim), data, attrs)
    dataset = xr.Dataset(variables, attrs={"trial_id": trial.id, **layout.meta_attrs(trial.attrs)})
    dataset = dataset.set_coords("time_ns")
    return xr.decode_cf(dataset, mask_and_scale=True, decode_times=True) if decode else dataset
