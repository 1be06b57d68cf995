"""Folder captures: ``color/*.png``, ``depth/*.png`` (uint16 mm), ``thermal/*.tiff`` (uint16 cK),
and ``timestamps.csv`` with one row ``stream,index,stamp_ns,path`` per frame."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TextIO

import cv2
import numpy as np
from numpy.typing import NDArray

from uwlpd.errors import SynthError
from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics

TIMESTAMPS_FILE = "timestamps.csv"
TIMESTAMPS_HEADER = "stream,index,stamp_ns,path"
_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1]


class FolderRecordingWriter:
    """Writes a folder capture into the directory ``path`` (created).

    Args:
        path: capture directory.
        color: color camera intrinsics (unused: a folder has no CameraInfo; trial.yaml holds them).
        thermal: thermal camera intrinsics (unused, as above).
        topics: unused; folder streams are named ``color``, ``depth``, ``thermal``.
    """

    def __init__(self, path: Path, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        self._root = path
        for name in ("color", "depth", "thermal"):
            (path / name).mkdir(parents=True, exist_ok=True)
        self._csv: TextIO = open(path / TIMESTAMPS_FILE, "w", encoding="utf-8", newline="\n")  # noqa: SIM115
        self._csv.write(TIMESTAMPS_HEADER + "\n")
        self._count = {"color": 0, "depth": 0, "thermal": 0}

    def _write(self, stream: str, stamp_ns: int, img: NDArray[Any], ext: str, params: list[int]) -> None:
        index = self._count[stream]
        self._count[stream] = index + 1
        rel = f"{stream}/{index:06d}.{ext}"
        if not cv2.imwrite(str(self._root / rel), img, params):
            raise SynthError(f"could not write {self._root / rel}")
        self._csv.write(f"{stream},{index},{stamp_ns},{rel}\n")

    def write_color(self, stamp_ns: int, rgb: NDArray[np.uint8]) -> None:
        """Write one (H, W, 3) uint8 RGB frame as PNG."""
        self._write("color", stamp_ns, np.ascontiguousarray(rgb[..., ::-1]), "png", _PNG)

    def write_depth(self, stamp_ns: int, depth_mm: NDArray[np.uint16]) -> None:
        """Write one (H, W) uint16 depth frame, millimetres, as 16-bit PNG."""
        self._write("depth", stamp_ns, depth_mm, "png", _PNG)

    def write_thermal(self, stamp_ns: int, counts: NDArray[np.uint16]) -> None:
        """Write one (h, w) uint16 thermal frame, centikelvin, as 16-bit TIFF."""
        self._write("thermal", stamp_ns, counts, "tiff", [])

    def close(self) -> None:
        """Close ``timestamps.csv``."""
        self._csv.close()
