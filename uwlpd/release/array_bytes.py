"""Bytes per array kind of a built release: what each kind of array costs to publish (``uwlpd release build``).

Kinds are ``color``, ``depth``, ``thermal``, ``labels`` (every ``labels/*``), ``time_ns`` and ``cache``
(derived arrays); the rest of the store (metadata, calibrations, catalog, shard indexes of none of these) is
``other``. Stored bytes come from the manifest's file sizes (Zarr) or the HDF5 datasets' storage sizes; raw
bytes are each array's shape times its item size, so ``raw / stored`` is what its codec buys.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from uwlpd.release.manifest import ReleaseManifest
from uwlpd.store import layout
from uwlpd.store.dataset import open_dataset

KINDS = ("color", "depth", "thermal", "labels", "time_ns", "cache", "other")


@dataclass
class KindBytes:
    """Stored and raw bytes of one kind of array."""

    stored: int = 0
    raw: int = 0


def array_kind(name: str) -> str:
    """The kind of a trial array named ``name`` (``labels/liquid`` -> ``labels``)."""
    head = name.split("/", 1)[0]
    return head if head in KINDS else "other"


def bytes_per_kind(release_dir: str | os.PathLike[str], manifest: ReleaseManifest) -> dict[str, KindBytes]:
    """Stored and raw bytes of each array kind of the (local) release at ``release_dir``."""
    out = {kind: KindBytes() for kind in KINDS}
    store = os.path.join(os.fspath(release_dir), manifest.store)
    prefix = f"{manifest.store}/{layout.TRIALS}/"
    with open_dataset(store) as ds:
        for tid in ds.trial_ids:
            for name, array in ds.trial(tid).arrays.items():
                out[array_kind(name)].raw += int(np.prod(array.shape)) * np.dtype(array.dtype).itemsize
        if manifest.store_format == "hdf5":
            _hdf5_stored(store, ds.trial_ids, out)
    if manifest.store_format == "zarr":
        for rel, entry in manifest.files.items():
            if rel.startswith(prefix):
                _tid, _, inside = rel[len(prefix):].partition("/")
                out[_zarr_kind(inside)].stored += entry.size
            elif rel.startswith(f"{manifest.store}/"):
                out["other"].stored += entry.size
    return out


def _zarr_kind(inside: str) -> str:
    """Kind of a file inside a trial group: ``color/c/0/0/0/0`` -> ``color``, ``zarr.json`` -> ``other``."""
    parts = inside.split("/")
    if len(parts) < 2:
        return "other"
    return array_kind("/".join(parts[:2]) if parts[0] in ("labels", "cache") else parts[0])


def _hdf5_stored(path: str, trial_ids: list[str], out: dict[str, KindBytes]) -> None:
    import h5py

    with h5py.File(path, "r") as f:
        for tid in trial_ids:
            group = f[layout.trial_path(tid)]

            def visit(name: str, obj: object, group_name: str = tid) -> None:
                if isinstance(obj, h5py.Dataset):
                    out[array_kind(name)].stored += int(obj.id.get_storage_size())

            group.visititems(visit)
        out["other"].stored += max(0, os.path.getsize(path) - sum(k.stored for k in out.values()))


def describe_bytes(kinds: dict[str, KindBytes], color_codec: str) -> list[str]:
    """Lines for the CLI: each kind's stored bytes, its raw bytes and the ratio."""
    lines = ["bytes by array kind (stored of raw):"]
    for kind, b in kinds.items():
        if not b.stored and not b.raw:
            continue
        ratio = f" ({b.raw / b.stored:.1f}x)" if b.raw and b.stored else ""
        raw = f" of {b.raw / 1e6:.1f} MB" if b.raw else ""
        codec = f"  {color_codec}" if kind == "color" else ""
        lines.append(f"  {kind:<8} {b.stored / 1e6:9.1f} MB{raw}{ratio}{codec}")
    return lines
