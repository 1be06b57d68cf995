"""What the dataset card and the Croissant file say about a release: counts, labelling, texts."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Any

from uwlpd.meta.dataset import DatasetInfo
from uwlpd.release.manifest import Split
from uwlpd.store import layout
from uwlpd.store.catalog import Scalar
from uwlpd.store.dataset import Dataset
from uwlpd.store.tables import ColumnType

ROBOT_COLLECTION = (
    "Real robot trials: a robot arm holding a source container (cup, bottle or mug) pre-filled with "
    "heated water pours into a target container by rotating its wrist, while a color+depth (RGB-D) "
    "camera and a thermal camera mounted just above it record the scene. The experimental variables "
    "(arm, source, target, fill, trajectory, motion, collection) were varied systematically; trials "
    "with an empty source are negative examples, and the test collection uses targets not seen in "
    "training."
)
SYNTHETIC_COLLECTION = (
    "Synthetic robot trials: made by uwlpd's generator (`uwlpd synth robot`), not recorded. A "
    "simulated two-camera rig (color+depth and thermal, in the real rig's geometry) watches a rendered "
    "source container pour warm water into a target container on a table, with simulated sensor "
    "noise, timing jitter and dropped frames. Their labels come from the same thermal pipeline as "
    "real trials, applied to the simulated thermal images."
)
SIM_COLLECTION = (
    "Simulated sequences are rendered from a liquid simulator with the liquid's full state "
    "known, over varied containers, textures, camera poses and background videos."
)
DATA_COLLECTION = f"{ROBOT_COLLECTION} {SIM_COLLECTION}"
"""The collection text of the UW Liquid Pouring Dataset itself (real robot trials and simulation)."""


def data_collection(rows: list[dict[str, Scalar]]) -> str:
    """The data-collection text for a release's catalog rows.

    Robot trials whose metadata says ``synthetic: true`` are described as synthetic; a release
    with both kinds says how many of each.
    """
    robot = [r for r in rows if r.get("domain") == "robot"]
    synthetic = sum(1 for r in robot if r.get("synthetic") is True)
    parts = []
    if synthetic and synthetic < len(robot):
        parts.append(f"{len(robot) - synthetic} of the {len(robot)} robot trials are real and {synthetic} "
                     "synthetic (catalog field `synthetic`).")
    if synthetic < len(robot) or not rows:
        parts.append(ROBOT_COLLECTION)
    if synthetic:
        parts.append(SYNTHETIC_COLLECTION)
    if any(r.get("domain") == "sim" for r in rows) or not rows:
        parts.append(SIM_COLLECTION)
    return "\n\n".join(parts)


LABELLING = (
    "Robot liquid labels are made automatically from the thermal camera: thermal frames are "
    "registered to the color image with a calibrated 2x3 affine (checkerboard corners seen by both "
    "cameras, SVD least squares); each frame is normalized to [0, 1] by its own min/max over valid "
    "pixels from the liquid onset on; pixels above the threshold are liquid; liquid on the fitted "
    "table plane is removed except above the target container's lip; optionally liquid nearer than "
    "near_m is dropped. Pixels the thermal camera does not see are invalid (labels/valid = 0), never "
    "liquid. Simulated labels come from the renderer (visible liquid, all liquid, objects on top)."
)
LIMITATIONS = [
    "Thermal labels see only visible heated liquid: occluded liquid is not labelled on robot trials.",
    "The thermal-to-color affine is exact only at the depth it was calibrated for; labels can be "
    "offset for liquid far from that depth.",
    "Automatic labels are thresholded, so thin or cooling streams may be missed and warm objects "
    "(a heated lid) may be labelled unless a depth filter was applied.",
    "One laboratory setting, water only, a fixed set of containers.",
]
USE_CASES = [
    "Training and evaluating liquid detection (visible liquid) and tracking (all liquid, sim) models.",
    "Studying robot pouring perception from RGB, depth, optical flow and their fusion.",
]


@dataclass
class ReleaseSummary:
    """Facts about a release gathered once from its store.

    Attributes:
        info: the dataset's info (with the release's content version).
        rows: the catalog rows, in trial order.
        counts: domain -> variable -> value -> trials (``Dataset.counts``).
        frames: total frames over all trials.
        labelling: ground-truth parameter -> distinct values used (from trial provenance).
        steps: ground-truth steps applied, in order of first appearance.
        splits: the release's splits.
        store: path of the store inside the release.
        store_format: ``"zarr"`` or ``"hdf5"``.
        changes: lines describing the changes from the parent release.
        site: the dataset browser's entry page inside the release (``site/index.html``), if it has one.
        types: catalog field -> its table type (``Catalog.types``), in column order: the types of
            ``trials.parquet`` and of the Croissant trial fields.
        split_rows: rows of ``splits.parquet`` (one per trial of each split).
    """

    info: DatasetInfo
    rows: list[dict[str, Scalar]]
    counts: dict[str, dict[str, dict[str, int]]]
    frames: int
    labelling: dict[str, list[Scalar]]
    steps: list[str]
    splits: dict[str, Split]
    store: str
    store_format: str
    changes: list[str] = field(default_factory=list)
    site: str | None = None
    types: dict[str, ColumnType] = field(default_factory=dict)
    split_rows: int = 0


def summarize(ds: Dataset, splits: dict[str, Split], store: str, changes: list[str]) -> ReleaseSummary:
    """Gather a :class:`ReleaseSummary` from an opened dataset (metadata and shapes only)."""
    labelling: dict[str, list[Scalar]] = {}
    steps: dict[str, None] = {}
    frames = 0
    for trial_id in ds.trial_ids:
        attrs = ds.backend.group_attrs(layout.trial_path(trial_id)) or {}
        provenance: dict[str, Any] = attrs.get("provenance") or {}
        for name, value in sorted((provenance.get("groundtruth") or {}).items()):
            values = labelling.setdefault(name, [])
            if value not in values:
                values.append(value)
        steps.update(dict.fromkeys(provenance.get("steps") or []))
        time_ns = ds.backend.arrays(layout.trial_path(trial_id)).get("time_ns")
        frames += int(time_ns.shape[0]) if time_ns is not None else 0
    return ReleaseSummary(
        info=ds.info, rows=list(ds.catalog.rows), counts=ds.counts(), frames=frames,
        labelling=labelling, steps=list(steps), splits=splits, store=store,
        store_format=ds.format, changes=changes, types=dict(ds.catalog.types),
    )


def table_columns(rows: list[dict[str, Scalar]]) -> list[str]:
    """Columns of the trial table: ``trial_id`` first, then every field in order of appearance."""
    names: dict[str, None] = {"trial_id": None}
    for row in rows:
        names.update(dict.fromkeys(row))
    return list(names)


def trials_csv(rows: list[dict[str, Scalar]]) -> bytes:
    """The catalog as CSV (``trials.csv``): one row per trial, empty cells for missing fields."""
    columns = table_columns(rows)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else _cell(row.get(c)) for c in columns])
    return out.getvalue().encode()


def _cell(value: Scalar) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)
