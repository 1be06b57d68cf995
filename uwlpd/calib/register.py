"""Registering thermal frames into color pixels with the calibration's affine."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.recordings.sync import Reindexed


def valid_mask(affine: np.ndarray, thermal_size: tuple[int, int], color_size: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: color pixels the thermal camera sees under ``affine``.

    A pixel is valid when its whole bilinear footprint lies inside the thermal image, so no
    valid pixel mixes in values from outside the view.

    Args:
        affine: 2x3 thermal -> color. thermal_size, color_size: (width, height), px.
    """
    ones = np.ones((thermal_size[1], thermal_size[0]), np.float32)
    warped = cv2.warpAffine(ones, np.asarray(affine, np.float64), color_size, flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return warped >= np.float32(0.999)


def register(frames: np.ndarray | Reindexed, affine: np.ndarray, color_size: tuple[int, int]) -> np.ndarray:
    """Warp thermal frames into color pixels, bilinear.

    Args:
        frames: (T, h, w) or (h, w) thermal values: uint16 counts or float deg C.
        affine: 2x3 thermal -> color. color_size: (width, height) of the color image.

    Returns:
        (T, H, W) or (H, W), uint16 for uint16 input (rounded) and float32 otherwise; outside
        the thermal view the nearest edge value is repeated (see :func:`valid_mask` for which
        pixels are seen).
    """
    matrix = np.asarray(affine, np.float64)
    single = frames.ndim == 2
    stack = frames[None] if single else frames
    dtype = np.uint16 if stack.dtype == np.uint16 else np.float32
    out = np.empty((len(stack), color_size[1], color_size[0]), dtype)
    for i, frame in enumerate(stack):
        cv2.warpAffine(frame.astype(dtype, copy=False), matrix, color_size, dst=out[i],
                       flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out[0] if single else out
