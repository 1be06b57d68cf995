"""A trial as a rerun recording (``.rrd``): color, depth as a point cloud, thermal, the liquid mask.

Needs ``rerun-sdk`` (the ``rerun`` extra: ``pip install 'uwlpd[rerun]'``), imported on first use.
Nothing is shown: the file is written and can be opened with ``rerun trial.rrd``.

Entities (see docs/rerun.md):

- ``camera``: the color camera's pinhole (static, from the trial's ``color_camera`` meta), so the
  depth image below it is drawn as a point cloud in 3D; camera axes right/down/forward.
- ``camera/color``: (H, W, 3) RGB; ``camera/depth``: depth, mm with ``meter = 1000``.
- ``camera/liquid``: the liquid mask as a segmentation image (class 0 ``background``,
  1 ``liquid``); ``camera/valid`` (robot trials): 1 where the thermal camera sees the pixel;
  ``camera/objects`` (sim trials): 0 none, 1 source, 2 target, 3 liquid.
- ``camera/thermal``: thermal registered to color, float32, deg C (raw counts where the trial's
  radiometry is relative); needs the trial's calibration in the dataset.
- ``thermal/raw``: the thermal frame as recorded, in its own pixels, same units.
- ``stats/liquid_px``: liquid pixels per frame (a scalar plot).
- ``trial``: the trial's metadata as a static JSON text document.

Timelines: ``time`` (from the trial's ``time_ns``, ns since the Unix epoch) and ``frame``.
"""

from __future__ import annotations

import json
import logging
import os
import uuid
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd.errors import ExportError, require
from uwlpd.meta.geometry import ThermalMap
from uwlpd.meta.trial import CameraModel
from uwlpd.progress import Progress, ProgressTask
from uwlpd.store.dataset import Dataset, Trial
from uwlpd.viz.trial import registered_thermal

logger = logging.getLogger(__name__)

APPLICATION_ID = "uwlpd"
DEPTH_UNITS_PER_M = 1000.0
"""Depth is stored in mm: 1000 units per metre."""

LIQUID_CLASSES = [(0, "background", (0, 0, 0, 0)), (1, "liquid", (0, 140, 255, 255))]
VALID_CLASSES = [(0, "not seen by thermal", (255, 0, 0, 255)), (1, "seen by thermal", (0, 0, 0, 0))]
OBJECT_CLASSES = [(0, "none", (0, 0, 0, 0)), (1, "source", (230, 159, 0, 255)),
                  (2, "target", (86, 180, 233, 255)), (3, "liquid", (0, 140, 255, 255))]
MASKS = {"liquid": LIQUID_CLASSES, "valid": VALID_CLASSES, "objects": OBJECT_CLASSES}
"""Label array (``labels/<name>``) -> its classes: (id, name, RGBA)."""


@dataclass
class RerunExport:
    """What :func:`export_rerun` wrote.

    Attributes:
        path: the ``.rrd`` file. frames: frames written. entities: entity paths written.
        notes: what was left out and why (e.g. no intrinsics, no calibration).
    """

    path: str
    frames: int
    entities: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def export_rerun(
    dataset: Dataset, trial_id: str, path: str | os.PathLike[str], *, every: int = 1,
    jpeg_quality: int | None = None, progress: Progress | None = None,
) -> RerunExport:
    """Write one trial as a rerun recording.

    The file is written under a hidden name beside ``path`` and renamed into place when complete.

    Args:
        dataset: the open dataset. trial_id: the trial.
        path: the ``.rrd`` to write (replaced if it exists).
        every: write every ``every``-th frame (1 = all); frames keep their own index and time.
        jpeg_quality: store color as JPEG of this quality (1-100) instead of raw RGB (smaller files).
        progress: gets an ``"export rerun"`` task in frames (``total``: the frames written), each
            event after a frame is logged, with its index as ``info["frame"]``.

    Returns:
        What was written.

    Raises:
        MissingDependencyError: rerun-sdk is not installed (the message gives the install command).
        TrialNotFoundError: no such trial.
    """
    rr: Any = require("rerun", "rerun")
    trial = dataset.trials[trial_id]
    out = os.fspath(path)
    if every < 1:
        raise ExportError(f"every must be at least 1, not {every}")
    folder, name = os.path.split(os.path.abspath(out))
    partial = os.path.join(folder, f".{name}.partial-{uuid.uuid4().hex[:8]}")
    result = RerunExport(out, len(range(0, len(trial), every)))
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"{dataset.info.name}/{trial_id}", send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    try:
        rec.save(partial)
        _log_static(rr, rec, dataset, trial, result)
        _log_frames(rr, rec, dataset, trial, result, range(0, len(trial), every), jpeg_quality,
                    ProgressTask(progress, "export rerun", result.frames, "frame"))
        rec.flush()
        rec.disconnect()
        os.replace(partial, out)
    except BaseException:
        rec.disconnect()
        if os.path.exists(partial):
            os.remove(partial)
        raise
    logger.info("wrote %s: trial %s, %d frames, entities %s", out, trial_id, result.frames, ", ".join(result.entities))
    return result


def camera_intrinsics(trial: Trial) -> CameraModel | None:
    """The color camera's pinhole at the stored image size, or ``None`` where the meta has none.

    A camera model recorded at another size than the stored color (a resized trial) is scaled to it.
    """
    camera = trial.meta.color_camera
    if camera is None:
        return None
    height, width = trial.color.shape[1:3]
    if (camera.width, camera.height) == (width, height):
        return camera
    sx, sy = width / camera.width, height / camera.height
    logger.info("trial %s: color camera %dx%d scaled to the stored %dx%d", trial.id, camera.width, camera.height,
                width, height)
    return camera.model_copy(update={"width": width, "height": height, "fx": camera.fx * sx, "fy": camera.fy * sy,
                                     "cx": (camera.cx + 0.5) * sx - 0.5, "cy": (camera.cy + 0.5) * sy - 0.5})


def _log_static(rr: Any, rec: Any, dataset: Dataset, trial: Trial, result: RerunExport) -> None:
    rec.log("trial", rr.TextDocument(json.dumps(trial.meta.model_dump(mode="json"), indent=2),
                                     media_type="text/plain"), static=True)
    result.entities.append("trial")
    camera = camera_intrinsics(trial)
    if camera is not None:
        rec.log("camera", rr.Pinhole(focal_length=[camera.fx, camera.fy], principal_point=[camera.cx, camera.cy],
                                     resolution=[camera.width, camera.height], camera_xyz=rr.ViewCoordinates.RDF),
                static=True)
        result.entities.append("camera")
    elif "depth" in trial.arrays:
        result.notes.append(f"trial {trial.id!r} has no color_camera intrinsics: depth is an image, not a point cloud")
    for name, classes in MASKS.items():
        if name in trial.labels:
            rec.log(f"camera/{name}", rr.AnnotationContext([rr.AnnotationInfo(id=i, label=label, color=rgba)
                                                             for i, label, rgba in classes]), static=True)


def _log_frames(rr: Any, rec: Any, dataset: Dataset, trial: Trial, result: RerunExport, frames: range,
                jpeg_quality: int | None, counter: ProgressTask) -> None:
    thermal_map = _thermal_map(dataset, trial, result)
    stamps_ns = np.asarray(trial.time_ns[:], np.int64)
    entities: dict[str, None] = {}
    for index in frames:
        rec.set_time("time", timestamp=np.datetime64(int(stamps_ns[index]), "ns"))
        rec.set_time("frame", sequence=index)
        for entity, archetype in _frame_archetypes(rr, trial, index, thermal_map, jpeg_quality):
            rec.log(entity, archetype)
            entities[entity] = None
        counter.advance(item=f"frame {index}", frame=index)
    result.entities.extend(entities)


def _frame_archetypes(rr: Any, trial: Trial, index: int, thermal_map: ThermalMap | None,
                      jpeg_quality: int | None) -> list[tuple[str, Any]]:
    color = rr.Image(np.asarray(trial.color[index]), color_model="RGB")
    out: list[tuple[str, Any]] = [("camera/color", color if jpeg_quality is None else color.compress(jpeg_quality))]
    if "depth" in trial.arrays:
        out.append(("camera/depth", rr.DepthImage(np.asarray(trial.depth[index]), meter=DEPTH_UNITS_PER_M)))
    for name in MASKS:
        if name in trial.labels:
            out.append((f"camera/{name}", rr.SegmentationImage(np.asarray(trial.labels[name][index]))))
    liquid_px = int(np.count_nonzero(trial.labels.liquid[index]))
    out.append(("stats/liquid_px", rr.Scalars(float(liquid_px))))
    if "thermal" in trial.arrays:
        raw = trial.thermal[index] if not trial.thermal_radiometry.has_temperature else trial.thermal_c(index)
        out.append(("thermal/raw", rr.Image(np.asarray(raw, np.float32), color_model="L")))
        if thermal_map is not None:
            out.append(("camera/thermal", rr.Image(registered_thermal(trial, index, thermal_map)[0], color_model="L")))
    return out


def _thermal_map(dataset: Dataset, trial: Trial, result: RerunExport) -> ThermalMap | None:
    if "thermal" not in trial.arrays:
        return None
    cid = trial.meta.calibration_id
    if cid is None or cid not in dataset.calibration_ids:
        result.notes.append(f"trial {trial.id!r}: calibration {cid!r} is not in the dataset, so thermal is not "
                            "registered to color (thermal/raw only)")
        return None
    return dataset.calibrations[cid].map
