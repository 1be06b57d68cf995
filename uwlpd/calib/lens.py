"""Lens models for calibration: read from a camera YAML, or estimated from the board views.

A camera YAML is either OpenCV's (``%YAML:1.0``, ``camera_matrix`` and ``distortion_coefficients``
as ``!!opencv-matrix``, ``image_width``/``image_height``) or ROS's ``camera_info`` file
(``image_width``, ``image_height``, ``camera_matrix: {data: [...]}``,
``distortion_coefficients: {data: [...]}``). Estimation uses ``cv2.calibrateCamera`` on the
board's known grid with radial ``k1`` only and square pixels: a few board views cannot pin down
more, and a second radial term extrapolates badly into image corners no board reached.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import yaml

from uwlpd.errors import CalibrationError
from uwlpd.meta.calibration import BoardSpec, LensMeta

DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)
"""How many distortion coefficients OpenCV's standard camera model takes."""
PINHOLE_MODELS = ("plumb_bob", "rational_polynomial")
"""ROS ``distortion_model`` names of that model (``equidistant``, the fisheye one, is another)."""
MIN_LENS_VIEWS = 4
"""Fewer board views than this give a lens estimate with a warning."""
MAX_RELATIVE_STD = 0.05
"""A focal length whose standard deviation exceeds this fraction of it is poorly determined."""
MAX_K1_STD = 0.05
"""... and so is a ``k1`` whose standard deviation exceeds this."""


def read_camera_yaml(path: str, source_size: tuple[int, int] | None = None) -> LensMeta:
    """A :class:`LensMeta` (source ``"file"``) from an OpenCV or ROS camera YAML.

    Args:
        source_size: (width, height) of the images it is for; a file for another size is an error.

    Raises:
        CalibrationError: unreadable file, missing fields, or a size that does not match.
    """
    if not os.path.isfile(path):
        raise CalibrationError(f"{path}: no such camera file")
    with open(path, encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    values = _opencv_yaml(path) if text.lstrip().startswith("%YAML") else _ros_yaml(path, text)
    try:
        k = np.asarray(values["camera_matrix"], np.float64).reshape(3, 3)
        d = np.asarray(values.get("distortion_coefficients", []), np.float64).ravel()
        width, height = int(values["image_width"]), int(values["image_height"])
    except (KeyError, ValueError, TypeError) as exc:
        raise CalibrationError(
            f"{path}: a camera file needs image_width, image_height and a 3x3 camera_matrix ({exc})"
        ) from None
    if d.size not in DISTORTION_LENGTHS:
        raise CalibrationError(
            f"{path}: {d.size} distortion coefficients; OpenCV's model takes {', '.join(map(str, DISTORTION_LENGTHS))}"
        )
    if str(values.get("distortion_model", "plumb_bob")) not in PINHOLE_MODELS:
        raise CalibrationError(
            f"{path}: distortion_model {values.get('distortion_model')!r} is not supported; "
            f"uwlpd models lenses as {' or '.join(PINHOLE_MODELS)} (OpenCV's standard model)"
        )
    if source_size is not None and (width, height) != tuple(source_size):
        raise CalibrationError(
            f"{path}: the camera file is for {width}x{height} images, these are {source_size[0]}x{source_size[1]}"
        )
    return LensMeta(width=width, height=height, fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]),
                    cy=float(k[1, 2]), distortion=[float(x) for x in d], source="file")


def _opencv_yaml(path: str) -> dict[str, Any]:
    try:
        storage = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        raise CalibrationError(f"{path}: not a readable OpenCV YAML file ({str(exc).strip()[:200]})") from None
    try:
        if not storage.isOpened():
            raise CalibrationError(f"{path}: not a readable OpenCV YAML file")
        out: dict[str, Any] = {}
        for key in ("camera_matrix", "distortion_coefficients"):
            node = storage.getNode(key)
            if not node.empty():
                out[key] = node.mat()
        for key in ("image_width", "image_height"):
            node = storage.getNode(key)
            if not node.empty():
                out[key] = node.real()
        return out
    finally:
        storage.release()


def _ros_yaml(path: str, text: str) -> dict[str, Any]:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrationError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise CalibrationError(f"{path}: expected a mapping with camera_matrix and distortion_coefficients")
    out = dict(data)
    for key in ("camera_matrix", "distortion_coefficients"):
        if isinstance(out.get(key), dict):
            out[key] = out[key].get("data")
    return out


def board_object_points(board: BoardSpec) -> np.ndarray:
    """(cols * rows, 3) float32 corners of the board in square units, row-major like the detector's."""
    ys, xs = np.mgrid[0:board.rows, 0:board.cols]
    return np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1).astype(np.float32)


def estimate_lens(views: Sequence[np.ndarray], board: BoardSpec, size: tuple[int, int],
                  camera: str) -> tuple[LensMeta, list[str]]:
    """Intrinsics and radial distortion (``k1``) of one camera from its board corners.

    Args:
        views: per view (cols * rows, 2) raw corners. size: (width, height). camera: name for messages.

    Returns:
        The lens (source ``"estimated"``) and warnings: too few views, or views too alike to
        determine the focal length or ``k1`` (their standard deviations are given).
    """
    if not views:
        raise CalibrationError(f"cannot estimate the {camera} lens: no board views")
    warnings = []
    flags = cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_ASPECT_RATIO
    if len(views) < MIN_LENS_VIEWS:
        flags |= cv2.CALIB_FIX_PRINCIPAL_POINT
        warnings.append(f"the {camera} lens is estimated from {len(views)} view(s) (fewer than {MIN_LENS_VIEWS}); "
                        "its principal point is held at the image centre and the estimate is weak")
    width, height = size
    guess = np.array([[max(width, height), 0.0, width / 2.0], [0.0, max(width, height), height / 2.0], [0, 0, 1]])
    objects = [board_object_points(board)] * len(views)
    images = [np.asarray(v, np.float32).reshape(-1, 1, 2) for v in views]
    try:
        rms, k, d, _, _, std, _, _ = cv2.calibrateCameraExtended(
            objects, images, (width, height), guess, np.zeros(5), flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS)
    except cv2.error as exc:
        raise CalibrationError(f"cannot estimate the {camera} lens from {len(views)} view(s): {exc.err}") from None
    std = np.asarray(std, np.float64).ravel()
    poorly_determined = std.size >= 5 and bool(np.all(np.isfinite(std[:5]))) and (
        std[0] > MAX_RELATIVE_STD * k[0, 0] or std[4] > MAX_K1_STD)
    if poorly_determined:
        warnings.append(f"the {camera} board views are too alike to determine the lens well (focal length "
                        f"{k[0, 0]:.1f} +- {std[0]:.1f} px, k1 {d.ravel()[0]:.3f} +- {std[4]:.3f}); "
                        "show the board tilted and in the image corners")
    lens = LensMeta(width=width, height=height, fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]),
                    cy=float(k[1, 2]), distortion=[float(x) for x in np.asarray(d).ravel()], source="estimated",
                    reprojection_rmse_px=float(rms))
    return lens, warnings
