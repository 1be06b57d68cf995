"""The paper's optical-flow baseline (after Yamaguchi & Atkeson 2016), as pure numpy/OpenCV.

Per frame: Farneback flow magnitude (the networks' flow, :func:`uwlpd.loaders.frame_flow`),
times a depth mask (pixels nearer than 1 m, smoothed by erode, dilate, dilate, erode with 7x7
squares), then the paper's ten steps (Baseline for the Robot Data Set):

1. erode, 3x3 square;  2. dilate, 3x3 square;
3. temporal filter of 5 frames: each pixel becomes the OR of the pixels it covers — on a
   magnitude image the OR is the maximum; the window is centred (t-2 .. t+2, clipped at the
   ends of the sequence) = A;
4. dilate 7x7;  5. erode 11x11;  6. dilate 13x13;
7. convolve with a 12x1 filter (12 high, 1 wide) of 1/12 = B;
8. mask A with B: A where B > 0, else 0;
9. the 12x1 filter of step 7 again;
10. scale to [0, 1]: per frame (default, as the paper: "the resulting image") by its min and
    max; a frame with no spread becomes 0. ``normalize="sequence"`` uses the whole sequence's.

Erosion and dilation are grey-level (min/max filters) so the magnitude survives as a
confidence: the more a pixel moves, the more likely it is liquid. Morphology treats the outside
of the image as neutral; the 12x1 filter treats it as zero. Depth 0 (no reading) is not near.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import ConfigDict, Field

from uwlpd.errors import ShapeError
from uwlpd.loaders.inputs import frame_flow
from uwlpd.meta.base import ParamsModel


class BaselineParams(ParamsModel):
    """Parameters of the baseline (defaults: the paper's, for 400x300 frames).

    Attributes:
        near_mm: depth mask keeps pixels with 0 < depth < near_mm (1 m).
        mask_kernel_px: square kernel of the depth mask's smoothing (7).
        temporal_frames: frames in the temporal OR of step 3 (5).
        normalize: step 10 per ``frame`` (paper) or per ``sequence``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "baseline parameters"

    near_mm: int = Field(default=1000, gt=0)
    mask_kernel_px: int = Field(default=7, gt=0)
    temporal_frames: int = Field(default=5, gt=0)
    normalize: Literal["frame", "sequence"] = "frame"


def _square(size: int) -> np.ndarray:
    return np.ones((size, size), np.uint8)


def erode(image: np.ndarray, size: int) -> np.ndarray:
    """Grey-level erosion (min filter) with a size x size square; (H, W) -> (H, W)."""
    return cv2.erode(image, _square(size))


def dilate(image: np.ndarray, size: int) -> np.ndarray:
    """Grey-level dilation (max filter) with a size x size square; (H, W) -> (H, W)."""
    return cv2.dilate(image, _square(size))


def vertical_mean(image: np.ndarray, height: int = 12) -> np.ndarray:
    """Convolve with a ``height`` x 1 filter of 1/height (zero outside the image).

    Args:
        image: (H, W) float32.
        height: filter height in pixels; the output row y averages rows y - height//2 ..
            y + (height-1)//2 (OpenCV's anchor for an even kernel).
    """
    kernel = np.full((height, 1), 1.0 / height, np.float32)
    return cv2.filter2D(image, cv2.CV_32F, kernel, borderType=cv2.BORDER_CONSTANT)


def temporal_or(frames: np.ndarray, size: int = 5) -> np.ndarray:
    """Per pixel, the maximum over a centred window of ``size`` frames (clipped at the ends).

    Args:
        frames: (T, H, W) float32.

    Returns:
        (T, H, W) float32.
    """
    out = frames.copy()
    before, after = (size - 1) // 2, size // 2
    for shift in range(1, max(before, after) + 1):
        if shift <= after:  # frame t sees t + shift
            np.maximum(out[:-shift], frames[shift:], out=out[:-shift])
        if shift <= before:  # frame t sees t - shift
            np.maximum(out[shift:], frames[:-shift], out=out[shift:])
    return out


def depth_mask(depth_mm: np.ndarray, near_mm: int = 1000, kernel_px: int = 7) -> np.ndarray:
    """Pixels nearer than ``near_mm``, smoothed: erode, dilate, dilate, erode (square kernels).

    Args:
        depth_mm: (H, W) uint16 millimetres, 0 = no reading (not near).

    Returns:
        (H, W) uint8 0/1.
    """
    near = ((depth_mm > 0) & (depth_mm < near_mm)).astype(np.uint8)
    return erode(dilate(dilate(erode(near, kernel_px), kernel_px), kernel_px), kernel_px)


def baseline_confidence(
    magnitude: np.ndarray, depth_mm: np.ndarray | None = None, params: BaselineParams | None = None,
) -> np.ndarray:
    """The ten filter steps on flow magnitudes.

    Args:
        magnitude: (T, H, W) float32 flow magnitude, pixels.
        depth_mm: (T, H, W) uint16 depth registered to the same pixels, or None for no mask.
        params: :class:`BaselineParams`.

    Returns:
        (T, H, W) float32 liquid confidence in [0, 1].
    """
    p = params or BaselineParams()
    if magnitude.ndim != 3 or (depth_mm is not None and depth_mm.shape != magnitude.shape):
        raise ShapeError(f"magnitude (T, H, W) and depth of the same shape expected, got {magnitude.shape} "
                         f"and {None if depth_mm is None else depth_mm.shape}")
    m = magnitude.astype(np.float32)
    if depth_mm is not None:
        m = m * np.stack([depth_mask(d, p.near_mm, p.mask_kernel_px) for d in depth_mm]).astype(np.float32)
    opened = np.stack([dilate(erode(f, 3), 3) for f in m])  # steps 1-2
    a = temporal_or(opened, p.temporal_frames)  # step 3
    b = np.stack([vertical_mean(dilate(erode(dilate(f, 7), 11), 13)) for f in a])  # steps 4-7
    c = np.where(b > 0, a, np.float32(0))  # step 8
    d = np.stack([vertical_mean(f) for f in c])  # step 9
    return scale_unit(d, per_frame=p.normalize == "frame")  # step 10


def scale_unit(values: np.ndarray, per_frame: bool = True) -> np.ndarray:
    """Min-max scale (T, H, W) values to [0, 1], per frame or over all; constant -> 0."""
    axes = (1, 2) if per_frame else (0, 1, 2)
    low = values.min(axis=axes, keepdims=True)
    spread = values.max(axis=axes, keepdims=True) - low
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(spread > 0, (values - low) / np.where(spread > 0, spread, 1), 0)
    return np.clip(out, 0, 1).astype(np.float32)


def baseline_from_frames(
    gray: np.ndarray, depth_mm: np.ndarray | None = None, params: BaselineParams | None = None,
) -> np.ndarray:
    """Baseline confidence of a gray sequence: flow magnitude per frame, then the filter.

    Args:
        gray: (T, H, W) uint8 (the paper: 400x300).
        depth_mm: (T, H, W) uint16 at the same size (resize with nearest neighbour), or None.
        params: :class:`BaselineParams`.

    Returns:
        (T, H, W) float32 in [0, 1].
    """
    if gray.ndim != 3 or gray.dtype != np.uint8:
        raise ShapeError(f"gray must be (T, H, W) uint8, got {gray.shape} {gray.dtype}")
    magnitude = np.stack([frame_flow(gray, i)[2] for i in range(len(gray))])
    return baseline_confidence(magnitude, depth_mm, params)
