"""Simulated ingest: render folders in the original Blender layout -> sim trials of a dataset.

A render folder (``uwlpd synth sim`` writes them; DESIGN.md, "Simulated data conventions") holds
``data%04d.png`` (RGB), ``ground_truth%04d.png`` (RGBA) and ``lip_loc.csv``, and is named from its
render variables; the name is parsed by :func:`uwlpd.synth.sim.parse_render_folder_name`, the one
place that mapping lives. One folder becomes one trial whose id is the folder name.

Ground truth (:func:`decode_ground_truth`): R = source, G = target, B = all liquid (occluded or
not), each 255 where that object covers the pixel; alpha = which object is on top (0 source,
~127 target, 255 liquid; 0 where none). Alpha is read to the nearest of 0 / 127 / 255 (bins
below 64, 64-191, 192 and up) and a channel counts where it is >= 128 (more than half covered),
so anti-aliased edges of real Blender renders decode to whole pixels; the generator's exact
values decode the same with any threshold. Then:

- ``labels/objects`` = 1 where alpha says source and R is set, 2 where alpha says target and G is
  set, 3 where alpha says liquid and B is set, else 0;
- ``labels/liquid`` (visible liquid, the detection target) = ``labels/objects == 3``;
- ``labels/liquid_all`` (all liquid, the tracking target) = B set.

Renders have no clock: frame ``i`` (the number in its file name) is stamped
``start_ns + round(i * 1e9 / fps)``. ``lip_loc.csv`` (``frame,x_px,y_px,x_m,y_m,z_m``) is kept as
``cache/lip_loc`` (T, 5) float32, NaN for frames it does not list: format v1 has no slot of its
own for it. A trial holds its frames in memory while it is written (6 bytes a pixel a frame).
"""

from __future__ import annotations

import csv
import hashlib
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
from pydantic import ConfigDict, Field

from uwlpd import __version__
from uwlpd.errors import ShapeError, SimIngestError, SynthError
from uwlpd.ingest.batch import IngestOptions, ingest_sources
from uwlpd.ingest.sources import ConvertedTrial, IngestReport
from uwlpd.meta.base import ParamsModel
from uwlpd.meta.color_codec import parse_color_codec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.trial import InputDigest, Provenance, Quality, SimTrialMeta, SimVariables
from uwlpd.progress import Progress

CHANNEL_MIN = 128
"""A ground-truth channel counts where it is at least this (more than half covered)."""

ALPHA_TARGET_MIN, ALPHA_LIQUID_MIN = 64, 192
"""Alpha below 64 = source on top, 64-191 = target (~127), 192 and up = liquid (255)."""

OBJECT_SOURCE, OBJECT_TARGET, OBJECT_LIQUID = 1, 2, 3
LIP_COLUMNS = ("x_px", "y_px", "x_m", "y_m", "z_m")

_FRAME_RE = re.compile(r"^(data|ground_truth)(\d+)\.png$")


class SimIngestParams(ParamsModel):
    """Options of :func:`ingest_sim` (the ``uwlpd ingest-sim`` flags).

    Attributes:
        fps: frame rate the stamps are made with (renders carry no clock), Hz.
        start_ns: stamp of frame 0, ns.
        format: ``zarr`` or ``hdf5``; default from the output's suffix.
        overwrite: replace trials already in the dataset.
        resume: leave trials already in the dataset alone (and say so), as ``uwlpd ingest
            --resume`` does (:mod:`uwlpd.ingest.batch`).
        wait_s: how long to wait for another writer of the dataset to finish, s (0: fail at once).
        color_codec: how a dataset the run creates stores color (``jpeg:95``; ``None``: lossless, or
            the existing dataset's codec).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "simulated ingest parameters"

    fps: float = Field(30.0, gt=0)
    start_ns: int = Field(0, ge=0)
    format: str | None = None
    overwrite: bool = False
    resume: bool = False
    wait_s: float = Field(0.0, ge=0)
    color_codec: str | None = None


@dataclass(frozen=True)
class RenderFolder:
    """A render folder found on disk: its variables and the frame numbers it has."""

    path: Path
    variables: SimVariables
    frames: tuple[int, ...]

    @property
    def trial_id(self) -> str:
        return self.path.name


@dataclass(frozen=True)
class RenderSource:
    """A render folder as an ingest :class:`~uwlpd.ingest.sources.Source` (stamped with ``fps`` and
    ``start_ns`` as :class:`SimIngestParams` says)."""

    folder: RenderFolder
    fps: float = 30.0
    start_ns: int = 0

    @property
    def name(self) -> str:
        return os.fspath(self.folder.path)

    def trial_id(self) -> str:
        return self.folder.trial_id

    def convert(self, vocabulary: dict[str, list[str | int]] | None) -> ConvertedTrial:
        meta, arrays = read_render(self.folder, SimIngestParams(fps=self.fps, start_ns=self.start_ns))
        return ConvertedTrial(meta, arrays, array_attrs={"cache/lip_loc": dict(LIP_ATTRS)} if "cache/lip_loc" in arrays
                              else {})


LIP_ATTRS = {"description": "lip of the source in the image and the world (lip_loc.csv)",
             "columns": list(LIP_COLUMNS), "units": "px, px, m, m, m"}
"""Attributes of ``cache/lip_loc``."""


def decode_ground_truth(rgba: np.ndarray) -> dict[str, np.ndarray]:
    """Labels of one ``ground_truth`` frame (see the module docstring for the rule).

    Args:
        rgba: (H, W, 4) uint8, channels R, G, B, alpha.

    Returns:
        ``labels/liquid``, ``labels/liquid_all``, ``labels/objects``: (H, W) uint8 each.

    Example:
        >>> px = np.array([[[255, 0, 0, 0], [255, 255, 0, 127], [0, 255, 255, 255], [0, 0, 255, 127]]],
        ...               np.uint8)
        >>> decode_ground_truth(px)["labels/objects"].tolist()  # source, target, liquid, hidden liquid
        [[1, 2, 3, 0]]
    """
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ShapeError(f"ground truth must be (H, W, 4) uint8 RGBA, got {rgba.shape} {rgba.dtype}")
    source, target, liquid = (rgba[..., c] >= CHANNEL_MIN for c in range(3))
    alpha = rgba[..., 3]
    objects = np.zeros(alpha.shape, np.uint8)
    objects[(alpha < ALPHA_TARGET_MIN) & source] = OBJECT_SOURCE
    objects[(alpha >= ALPHA_TARGET_MIN) & (alpha < ALPHA_LIQUID_MIN) & target] = OBJECT_TARGET
    objects[(alpha >= ALPHA_LIQUID_MIN) & liquid] = OBJECT_LIQUID
    return {
        "labels/liquid": (objects == OBJECT_LIQUID).astype(np.uint8),
        "labels/liquid_all": liquid.astype(np.uint8),
        "labels/objects": objects,
    }


def scan_render_folder(path: str | os.PathLike[str]) -> RenderFolder:
    """Parse a render folder's name and list its frames.

    Raises:
        SimIngestError: not a folder, a name off the layout, no frames, or frames whose color and
            ground truth do not pair up.
    """
    folder = Path(path).absolute()  # absolute: sources travel to workers with another working directory
    if not folder.is_dir():
        raise SimIngestError(f"{folder}: not a render folder (no such directory)")
    try:
        variables = _parse_name(folder.name)
    except SynthError as exc:
        raise SimIngestError(f"{folder}: {exc}") from None
    found: dict[str, set[int]] = {"data": set(), "ground_truth": set()}
    for entry in os.listdir(folder):
        m = _FRAME_RE.match(entry)
        if m:
            found[m[1]].add(int(m[2]))
    if not found["data"]:
        raise SimIngestError(f"{folder}: no data%04d.png frames")
    unpaired = sorted(found["data"] ^ found["ground_truth"])
    if unpaired:
        shown = ", ".join(str(i) for i in unpaired[:5]) + (" ..." if len(unpaired) > 5 else "")
        raise SimIngestError(f"{folder}: frames {shown} lack their data or ground_truth PNG")
    return RenderFolder(folder, variables, tuple(sorted(found["data"])))


def _parse_name(name: str) -> SimVariables:
    from uwlpd.synth.sim import parse_render_folder_name

    return parse_render_folder_name(name)


def _read_png(path: Path, channels: int) -> np.ndarray:
    """An 8-bit RGB (3) or RGBA (4) frame; 16-bit PNGs are scaled down to 8 bits."""
    read = cv2.imread(os.fspath(path), cv2.IMREAD_UNCHANGED)
    if read is None:
        raise SimIngestError(f"{path}: not a readable PNG")
    image = np.asarray(read)
    if image.dtype == np.uint16:
        image = (image.astype(np.uint16) >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise SimIngestError(f"{path}: expected an 8- or 16-bit PNG, got {image.dtype}")
    if image.ndim == 2 or image.shape[2] < channels:
        have = 1 if image.ndim == 2 else image.shape[2]
        raise SimIngestError(f"{path}: expected {channels} channels, the PNG has {have}")
    order = [2, 1, 0, 3][:channels]  # OpenCV reads BGR(A)
    return np.ascontiguousarray(image[..., order])


def read_render(
    folder: RenderFolder, params: SimIngestParams | None = None,
) -> tuple[SimTrialMeta, dict[str, Any]]:
    """A render folder as a sim trial: its TrialMeta and arrays (all in memory).

    Returns:
        (meta, arrays) with ``time_ns``, ``color``, ``labels/liquid``, ``labels/liquid_all``,
        ``labels/objects`` and, when ``lip_loc.csv`` exists, ``cache/lip_loc``.

    Raises:
        SimIngestError: a frame is unreadable or differs in size from frame 0.
    """
    p = params or SimIngestParams()
    colors: list[np.ndarray] = []
    labels: list[dict[str, np.ndarray]] = []
    for i in folder.frames:
        color = _read_png(folder.path / f"data{i:04d}.png", 3)
        rgba = _read_png(folder.path / f"ground_truth{i:04d}.png", 4)
        if color.shape[:2] != rgba.shape[:2] or (colors and color.shape != colors[0].shape):
            raise SimIngestError(f"{folder.path}: frame {i} is {color.shape[1]}x{color.shape[0]} (ground "
                                 f"truth {rgba.shape[1]}x{rgba.shape[0]}); frames must all be one size")
        colors.append(color)
        labels.append(decode_ground_truth(rgba))
    frames = np.asarray(folder.frames, np.int64)
    arrays: dict[str, Any] = {
        "time_ns": p.start_ns + np.rint(frames * (1e9 / p.fps)).astype(np.int64),
        "color": np.stack(colors),
        **{name: np.stack([f[name] for f in labels]) for name in labels[0]},
    }
    lip = _read_lip(folder)
    if lip is not None:
        arrays["cache/lip_loc"] = lip
    return _meta(folder, len(colors)), arrays


def _read_lip(folder: RenderFolder) -> np.ndarray | None:
    """``lip_loc.csv`` as (T, 5) float32 in frame order (NaN rows for frames it lacks)."""
    path = folder.path / "lip_loc.csv"
    if not path.is_file():
        return None
    out = np.full((len(folder.frames), len(LIP_COLUMNS)), np.nan, np.float32)
    row_of = {f: i for i, f in enumerate(folder.frames)}
    try:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                i = row_of.get(int(row["frame"]))
                if i is not None:
                    out[i] = [float(row[c]) for c in LIP_COLUMNS]
    except (KeyError, ValueError, TypeError) as exc:
        raise SimIngestError(f"{path}: expected columns frame,{','.join(LIP_COLUMNS)} ({exc})") from None
    return out


def _meta(folder: RenderFolder, frames: int) -> SimTrialMeta:
    provenance = Provenance(uwlpd_version=__version__, created=_now(), tool="uwlpd ingest-sim",
                            inputs=[folder_digest(folder.path)])
    return SimTrialMeta(trial_id=folder.trial_id, variables=folder.variables,
                        provenance=provenance, quality=Quality(frames=frames))


def folder_digest(path: Path) -> InputDigest:
    """One digest for a whole folder: sha256 over its files' names and bytes, in name order."""
    digest, size = hashlib.sha256(), 0
    for name in sorted(os.listdir(path)):
        file = path / name
        if file.is_file():
            data = file.read_bytes()
            digest.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
            size += len(data)
    return InputDigest(path=path.name + "/", sha256=digest.hexdigest(), size_bytes=size)


def _now() -> str:
    import datetime as dt

    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def ingest_sim(
    render_dirs: Iterable[str | os.PathLike[str]], output: str | os.PathLike[str],
    params: SimIngestParams | None = None, progress: Progress | None = None, *,
    storage_options: Mapping[str, Any] | None = None,
) -> IngestReport:
    """Write one sim trial per render folder into the dataset at ``output`` (created if needed).

    Every folder is scanned (names parsed, frames paired) before anything is written, so a bad
    folder stops the run before it starts. The folders are then ingested as sources by
    :func:`~uwlpd.ingest.batch.ingest_sources`, as robot recordings are.

    Args:
        render_dirs: render folders (Blender layout).
        output: dataset path or URL.
        params: :class:`SimIngestParams`.
        progress: an ``"ingest"`` task, one event per folder once it is written, skipped or failed
            (its :class:`TrialOutcome` in ``info["outcome"]``; see :func:`~uwlpd.ingest.batch.ingest_sources`).
        storage_options: of the fsspec file system of a remote ``output`` (credentials,
            ``endpoint_url``; :mod:`uwlpd.store.remote`); never logged nor written into the dataset.

    Raises:
        SimIngestError: a folder is not a render folder, or two folders share a name.
        IngestError: a folder failed (its trial is already in the dataset without ``overwrite`` or
            ``resume``, or its frames cannot be read); the report is in ``.report``.
    """
    p = params or SimIngestParams()
    folders = [scan_render_folder(d) for d in render_dirs]
    ids = [f.trial_id for f in folders]
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise SimIngestError(f"render folders given twice (trial ids must be unique): {', '.join(twice)}")
    url = os.fspath(output)
    name = os.path.splitext(os.path.basename(url.rstrip("/")))[0] or "uwlpd-sim"
    options = IngestOptions(format=p.format, overwrite=p.overwrite, resume=p.resume, wait_s=p.wait_s,
                            color_codec=None if p.color_codec is None else parse_color_codec(p.color_codec),
                            info=DatasetInfo(name=name, description="simulated renders (uwlpd ingest-sim)"),
                            storage_options=dict(storage_options or {}))
    sources = [RenderSource(f, p.fps, p.start_ns) for f in folders]
    return ingest_sources(sources, url, options, progress)
