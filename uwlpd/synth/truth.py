"""The generator's truth, written beside each recording as ``truth.npz`` (the ingest never reads it).

Arrays (all keys optional except ``kind`` and the cameras; robot recordings have the masks,
calibration recordings the board):

=========================  ==================  =================================================
key                        shape, dtype        meaning
=========================  ==================  =================================================
kind                       () str              ``"robot"`` or ``"calibration"``
color_stamp_ns             (T,) int64          header stamp of each *recorded* color frame
liquid                     (T, H, W) uint8     1 where liquid is the nearest surface (visible)
liquid_all                 (T, H, W) uint8     1 where any liquid lies on the ray (incl. hidden)
affine_thermal_to_color    (2, 3) float64      exact ``T @ [x_t, y_t, 1] = [x_c, y_c]`` at
                                               ``affine_depth_m``
affine_depth_m             () float64          color-frame depth where the affine is exact, m
parallax_px_m              (2,) float64        parallax ``s``: at depth ``Z`` the affine's last
                                               column gains ``s * (1/Z - 1/affine_depth_m)``
table_plane                (4,) float64        ``n·X + d = 0`` in the color camera frame, metres
color_pose, thermal_pose   (4, 4) float64      camera-to-world transforms (world: z up, metres)
color_K, thermal_K         (3, 3) float64      intrinsic matrices
onset_frame                () int64            first recorded color frame with liquid; -1: none
board_visible              (T,) bool           calibration: board in view of both cameras
board_depth_m              (T,) float64        calibration: color-frame depth of the board centre
corners_color              (T, N, 2) float32   calibration: true inner corners, color px (NaN off)
corners_thermal            (T, N, 2) float32   calibration: true inner corners, thermal px
=========================  ==================  =================================================

Masks are stored bit-packed along the width (``np.packbits``) and unpacked by :func:`load_truth`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uwlpd.errors import SynthError, SynthTruthNotFoundError

TRUTH_FILE = "truth.npz"
_MASKS = ("liquid", "liquid_all")


@dataclass(frozen=True)
class Truth:
    """What the generator knows about one recording. See the module docstring for every field."""

    kind: str
    color_K: NDArray[np.float64]
    thermal_K: NDArray[np.float64]
    color_pose: NDArray[np.float64]
    thermal_pose: NDArray[np.float64]
    affine_thermal_to_color: NDArray[np.float64]
    affine_depth_m: float
    color_stamp_ns: NDArray[np.int64]
    parallax_px_m: NDArray[np.float64] | None = None
    table_plane: NDArray[np.float64] | None = None
    onset_frame: int = -1
    liquid: NDArray[np.uint8] | None = None
    liquid_all: NDArray[np.uint8] | None = None
    extra: dict[str, NDArray[Any]] = field(default_factory=dict)

    @property
    def onset(self) -> int | None:
        """First recorded color frame with liquid, ``None`` if there is none."""
        return None if self.onset_frame < 0 else self.onset_frame


def save_truth(path: Path, truth: Truth) -> None:
    """Write ``truth`` to ``path`` (an ``.npz``) atomically."""
    arrays: dict[str, Any] = {
        "kind": np.array(truth.kind),
        "color_K": truth.color_K,
        "thermal_K": truth.thermal_K,
        "color_pose": truth.color_pose,
        "thermal_pose": truth.thermal_pose,
        "affine_thermal_to_color": truth.affine_thermal_to_color,
        "affine_depth_m": np.float64(truth.affine_depth_m),
        "color_stamp_ns": truth.color_stamp_ns,
        "onset_frame": np.int64(truth.onset_frame),
    }
    for name in ("table_plane", "parallax_px_m"):
        if getattr(truth, name) is not None:
            arrays[name] = getattr(truth, name)
    for name in _MASKS:
        mask = getattr(truth, name)
        if mask is not None:
            arrays[name + "_packed"] = np.packbits(mask.astype(bool), axis=-1)
            arrays[name + "_width"] = np.int64(mask.shape[-1])
    arrays.update(truth.extra)
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def load_truth(path: str | os.PathLike[str]) -> Truth:
    """Read the truth of a recording.

    Args:
        path: the ``truth.npz`` itself, or the recording's directory that holds it.

    Raises:
        SynthError: the file is missing or is not a uwlpd synth truth file.
    """
    p = Path(path)
    if p.is_dir():
        p = p / TRUTH_FILE
    if not p.is_file():
        raise SynthTruthNotFoundError(f"no generator truth at {p}: it is written by 'uwlpd synth'")
    with np.load(p, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    try:
        masks: dict[str, Any] = {
            name: np.unpackbits(data.pop(name + "_packed"), axis=-1, count=int(data.pop(name + "_width")))
            for name in _MASKS
            if name + "_packed" in data
        }
        known: dict[str, Any] = {k: data.pop(k) for k in list(data) if k in Truth.__dataclass_fields__}
        return Truth(
            kind=str(known.pop("kind")),
            affine_depth_m=float(known.pop("affine_depth_m")),
            onset_frame=int(known.pop("onset_frame", -1)),
            **known,
            **masks,
            extra=data,
        )
    except (KeyError, TypeError) as exc:
        raise SynthError(f"{p} is not a uwlpd synth truth file: {exc}") from exc
