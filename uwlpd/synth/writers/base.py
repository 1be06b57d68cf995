"""What every recording writer shares: topic names, frame ids and the CameraInfo contents."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from uwlpd.meta import CameraModel


class Topics(BaseModel):
    """Topic names and frame ids of a recording (defaults follow the usual ROS camera drivers)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    color: str = Field("/camera/color/image_raw", description="Color images, rgb8.")
    depth: str = Field("/camera/depth/image_raw", description="Depth registered to color, 16UC1 mm.")
    thermal: str = Field("/thermal/image_raw", description="Thermal images, mono16 centikelvin.")
    color_info: str = Field("/camera/color/camera_info", description="CameraInfo of the color camera.")
    thermal_info: str = Field("/thermal/camera_info", description="CameraInfo of the thermal camera.")
    color_frame_id: str = Field("camera_color_optical_frame", description="frame_id of color and depth.")
    thermal_frame_id: str = Field("thermal_optical_frame", description="frame_id of thermal.")


class RecordingWriter(Protocol):
    """A raw capture being written; images arrive in time order per stream."""

    def write_color(self, stamp_ns: int, rgb: NDArray[np.uint8]) -> None:
        """Write one (H, W, 3) uint8 RGB frame and its CameraInfo."""

    def write_depth(self, stamp_ns: int, depth_mm: NDArray[np.uint16]) -> None:
        """Write one (H, W) uint16 depth frame, millimetres."""

    def write_thermal(self, stamp_ns: int, counts: NDArray[np.uint16]) -> None:
        """Write one (h, w) uint16 thermal frame, centikelvin, and its CameraInfo."""

    def close(self) -> None:
        """Finish the file(s)."""


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """ns since the epoch → (sec, nanosec)."""
    return stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000


def camera_info_fields(model: CameraModel) -> dict[str, object]:
    """CameraInfo contents of ``model`` (lowercase ROS 2 names; ``d``, ``k``, ``r``, ``p``)."""
    k = [model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0]
    p = [model.fx, 0.0, model.cx, 0.0, 0.0, model.fy, model.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    d = list(model.distortion) or [0.0] * 5
    return {
        "height": model.height,
        "width": model.width,
        "distortion_model": "plumb_bob",
        "d": d,
        "k": k,
        "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        "p": p,
        "binning_x": 0,
        "binning_y": 0,
    }
