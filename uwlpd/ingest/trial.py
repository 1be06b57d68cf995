"""One recording -> one labelled trial: read, sync, register, ground truth, provenance."""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd import __version__
from uwlpd.errors import CalibrationError, MetadataError, ThermalBitDepthError, UwlpdError
from uwlpd.groundtruth import GroundTruthInputs, GroundTruthParams, ground_truth
from uwlpd.ingest.sources import ConvertedTrial
from uwlpd.meta.calibration import Calibration, CalibrationMeta
from uwlpd.meta.radiometry import CENTIKELVIN, ThermalRadiometry, parse_radiometry
from uwlpd.meta.trial import CameraModel, InputDigest, Provenance, RobotTrialMeta, parse_trial_meta
from uwlpd.recordings import Recording, open_recording
from uwlpd.recordings.base import read_sidecar
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.sync import Frames, reindexed, synchronise

GROUND_TRUTH_STEPS = ("register", "normalize", "threshold", "parallax", "table", "depth_filter")


@dataclass(frozen=True)
class RecordingSource:
    """A robot recording as an ingest :class:`~uwlpd.ingest.sources.Source`: converted with
    :func:`convert_recording` against ``calibration`` (the other fields as that function takes them)."""

    path: str
    calibration: CalibrationMeta
    params: GroundTruthParams = field(default_factory=GroundTruthParams)
    topics: dict[str, str | None] = field(default_factory=dict)
    radiometry: ThermalRadiometry | None = None
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS

    @property
    def name(self) -> str:
        return self.path

    def trial_id(self) -> str | None:
        """The ``trial_id`` of the recording's trial.yaml (``None`` if it has none or it is unreadable)."""
        try:
            sidecar = read_sidecar(self.path)
        except UwlpdError:
            return None
        value = (sidecar or {}).get("trial_id")
        return str(value) if value is not None else None

    def convert(self, vocabulary: dict[str, list[str | int]] | None) -> ConvertedTrial:
        return convert_recording(self.path, self.calibration, self.params, vocabulary=vocabulary,
                                 topics=self.topics, radiometry=self.radiometry,
                                 max_image_pixels=self.max_image_pixels)


def recording_files(path: str) -> list[str]:
    """Every file a recording consists of (the file itself, or all files of a folder capture)."""
    if os.path.isfile(path):
        return [path]
    out = []
    for root, _dirs, files in os.walk(path):
        out += [os.path.join(root, f) for f in files]
    return sorted(out)


def digest_inputs(path: str) -> list[InputDigest]:
    """sha256 and size of each file of a recording, read in 4 MiB blocks."""
    base = path if os.path.isdir(path) else os.path.dirname(path)
    digests = []
    for name in recording_files(path):
        h = hashlib.sha256()
        with open(name, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 22), b""):
                h.update(block)
        digests.append(InputDigest(path=os.path.relpath(name, base), sha256=h.hexdigest(),
                                   size_bytes=os.path.getsize(name)))
    return digests


def trial_meta_of(recording: Recording, vocabulary: dict[str, list[str | int]] | None = None) -> RobotTrialMeta:
    """The recording's sidecar TrialMeta, with camera models from the recording when it has them."""
    if recording.sidecar is None:
        raise MetadataError(f"{recording.path}: no trial.yaml (TrialMeta) next to the recording")
    data: dict[str, Any] = dict(recording.sidecar)
    data.setdefault("domain", "robot")
    if isinstance(data.get("thermal_radiometry"), str):  # a preset name or linear:SCALE,OFFSET
        where = f"{recording.path}: trial.yaml thermal_radiometry"
        data["thermal_radiometry"] = parse_radiometry(data["thermal_radiometry"], where).model_dump(mode="json")
    for role in ("color", "thermal"):
        if f"{role}_camera" not in data and role in recording.cameras:
            data[f"{role}_camera"] = recording.cameras[role].model_dump(mode="json")
    meta = parse_trial_meta(data, vocabulary)
    if not isinstance(meta, RobotTrialMeta):
        raise MetadataError(f"{recording.path}: trial.yaml describes a {meta.domain} trial, not a robot recording")
    if meta.color_camera is None:
        raise MetadataError(f"{recording.path}: no color camera intrinsics (CameraInfo or trial.yaml color_camera)")
    return meta


def convert_recording(
    path: str, calibration: CalibrationMeta, params: GroundTruthParams | None = None, *,
    vocabulary: dict[str, list[str | int]] | None = None, topics: dict[str, str | None] | None = None,
    radiometry: ThermalRadiometry | None = None, max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS,
) -> ConvertedTrial:
    """Read, synchronise and label one robot recording.

    ``topics`` overrides the stream choice: ``{"color": "/cam/rgb", "depth": None, ...}``.
    ``radiometry`` overrides trial.yaml's ``thermal_radiometry`` (default centikelvin); the
    profile used is recorded in the trial's metadata and provenance. ``max_image_pixels`` is the
    decoded-size limit of compressed images (``open_recording``).

    Raises:
        RecordingError (and subclasses), MetadataError, GroundTruthError (ThermalBitDepthError:
        8-bit thermal frames with a profile that is not relative).
    """
    params = params or GroundTruthParams()
    with ThreadPoolExecutor(1, thread_name_prefix="uwlpd-digest") as pool:
        digests = pool.submit(digest_inputs, path)  # hashed while the recording is decoded and labelled
        return _convert(path, calibration, params, vocabulary, topics or {}, radiometry, digests, max_image_pixels)


def _convert(path: str, calibration: CalibrationMeta, params: GroundTruthParams,
             vocabulary: dict[str, list[str | int]] | None, topics: dict[str, str | None],
             radiometry: ThermalRadiometry | None, digests: Future[list[InputDigest]],
             max_image_pixels: int) -> ConvertedTrial:
    timings: dict[str, float] = {}
    start = time.perf_counter()
    recording = open_recording(path, color_topic=topics.get("color"), depth_topic=topics.get("depth"),
                               thermal_topic=topics.get("thermal"), max_image_pixels=max_image_pixels)
    recording.require("color", "depth", "thermal")
    meta = trial_meta_of(recording, vocabulary)
    profile = radiometry or meta.thermal_radiometry or CENTIKELVIN
    meta = meta.model_copy(update={"thermal_radiometry": profile})
    timings["decode"] = time.perf_counter() - start
    check_camera_sizes(recording, meta)
    _check_sizes(recording, calibration)
    check_bit_depth(recording, meta.trial_id, profile)
    sync = synchronise(recording)
    color = reindexed(recording.color.frames, sync.color)
    depth = reindexed(recording.depth.frames, sync.depth)
    counts = reindexed(recording.thermal.frames, sync.thermal)
    timings["sync"] = time.perf_counter() - start - timings["decode"]
    gt = ground_truth(_inputs(meta, calibration, depth, counts), params, where=f"trial {meta.trial_id!r}")
    timings.update({f"groundtruth.{k}": v for k, v in gt.timings_s.items()})
    quality = sync.quality.model_copy(update={"valid_fraction": float(gt.valid.mean()), "onset_frame": gt.onset})
    provenance = Provenance(
        uwlpd_version=__version__, created=dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        inputs=digests.result(), calibration_id=calibration.calibration_id,
        groundtruth={**params.model_dump(mode="json"), "thermal_radiometry": profile.as_text()},
        steps=_steps(params, calibration),
    )
    meta = meta.model_copy(update={"calibration_id": calibration.calibration_id, "provenance": provenance,
                                   "quality": quality})
    arrays = {"time_ns": sync.time_ns, "color": color, "depth": depth, "thermal": counts,
              "labels/liquid": gt.liquid, "labels/valid": np.broadcast_to(gt.valid, gt.liquid.shape),
              "sync/depth_residual_ns": sync.depth_residual_ns, "sync/thermal_residual_ns": sync.thermal_residual_ns}
    return ConvertedTrial(meta, arrays, timings)


def _check_sizes(recording: Recording, calibration: CalibrationMeta) -> None:
    color = [recording.color.frames.shape[2], recording.color.frames.shape[1]]
    thermal = [recording.thermal.frames.shape[2], recording.thermal.frames.shape[1]]
    if color != calibration.color_size or thermal != calibration.thermal_size:
        raise CalibrationError(
            f"{recording.path}: color {color[0]}x{color[1]} and thermal {thermal[0]}x{thermal[1]} do not match "
            f"calibration {calibration.calibration_id!r} (color {_size(calibration.color_size)}, "
            f"thermal {_size(calibration.thermal_size)})"
        )


def check_camera_sizes(recording: Recording, meta: RobotTrialMeta) -> None:
    """Refuse camera models whose size is not that of the images they describe.

    ``color_camera`` must be the size of the color (and depth) frames, ``thermal_camera`` that of
    the thermal frames; each comes from trial.yaml or, where trial.yaml has none, the recording's
    CameraInfo.

    Raises:
        MetadataError: naming the recording, where the model came from, the field and both sizes.
    """
    for role, model in (("color", meta.color_camera), ("thermal", meta.thermal_camera)):
        if model is None or role not in recording.streams:
            continue
        frames = recording.streams[role].frames
        height, width = int(frames.shape[1]), int(frames.shape[2])
        wrong = [f for f, want in (("width", width), ("height", height)) if getattr(model, f) != want]
        if wrong:
            given = (f"trial.yaml {role}_camera" if f"{role}_camera" in (recording.sidecar or {})
                     else f"the {role} CameraInfo (used as {role}_camera)")
            fields = " and ".join(f"{role}_camera.{f}" for f in wrong)
            raise MetadataError(
                f"{recording.path}: {given} is {model.width}x{model.height} but the {role} images are "
                f"{width}x{height} (width x height); {fields} must match the images"
            )


def check_bit_depth(recording: Recording, trial_id: str, radiometry: ThermalRadiometry) -> None:
    """Refuse ground truth from 8-bit thermal frames unless the profile is ``relative``.

    8-bit thermal images are a display rendering (each frame or the camera stretches the
    scene to 0-255), so their values are no temperature, and a temperature scale would put the
    onset at a meaningless 50 C.

    Raises:
        ThermalBitDepthError: naming the recording, the trial and what to pass.
    """
    stream = recording.thermal
    if stream.source_dtype == "uint8" and radiometry.has_temperature:
        raise ThermalBitDepthError(
            f"{recording.path} (trial {trial_id!r}): thermal stream {stream.topic!r} holds 8-bit frames, which "
            f"carry no temperature, but the thermal radiometry is {radiometry.describe()}; ground truth from 8-bit "
            "thermal needs the relative profile: pass --thermal-radiometry relative (or set "
            "thermal_radiometry: relative in trial.yaml)"
        )


def _size(size: list[int]) -> str:
    return f"{size[0]}x{size[1]}"


def _inputs(
    meta: RobotTrialMeta, calibration: CalibrationMeta, depth: Frames, counts: Frames
) -> GroundTruthInputs:
    camera: CameraModel = meta.color_camera  # type: ignore[assignment]
    return GroundTruthInputs(
        depth_mm=depth, thermal=counts, thermal_map=Calibration(calibration).map, camera=camera,
        radiometry=meta.thermal_radiometry or CENTIKELVIN,
        moving_target=meta.variables.motion == "high", onset_frame=meta.onset_frame, near_m=meta.near_m,
    )


def _steps(params: GroundTruthParams, calibration: CalibrationMeta) -> list[str]:
    """The steps applied: registration at depth only with a calibration that measured the parallax."""
    on = {"parallax": params.use_parallax and calibration.parallax_px_m is not None,
          "table": params.use_table, "depth_filter": params.use_depth_filter}
    return [s for s in GROUND_TRUTH_STEPS if on.get(s, True)]
