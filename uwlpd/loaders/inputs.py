"""Network inputs as pure functions on numpy frames: gray, optical flow, resizing, crops, one-hot.

Conventions: images are (H, W, 3) uint8 RGB or (H, W) uint8 gray; sizes are ``(width, height)``
as OpenCV takes them; network tensors are channels-first float32.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from uwlpd.errors import LoaderError, ShapeError

FULL_SIZE = (400, 300)
"""(width, height) the paper scales full frames to."""

CROP_PX = 160
"""Side of the square pre-training crops, pixels."""

TRACKING_SIZE = (130, 100)
"""(width, height) of the one-hot object input for tracking."""

FARNEBACK = {"pyr_scale": 0.5, "levels": 3, "winsize": 15, "iterations": 3, "poly_n": 5, "poly_sigma": 1.2}
"""``cv2.calcOpticalFlowFarneback`` parameters of the paper (Network Input)."""

OBJECT_CLASSES = (1, 2, 3)
"""``labels/objects`` values one-hot encoded as channels: source, target, liquid (0 = none)."""


def _check_ndim(name: str, array: np.ndarray, ndim: int, dtype: type | None = None) -> None:
    if array.ndim != ndim or (dtype is not None and array.dtype != dtype):
        want = f"{ndim}-D" + (f" {np.dtype(dtype)}" if dtype is not None else "")
        raise ShapeError(f"{name}: expected a {want} array, got shape {array.shape} dtype {array.dtype}")


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """RGB to gray (ITU-R BT.601 luma, as ``cv2.COLOR_RGB2GRAY``).

    Args:
        rgb: (H, W, 3) uint8 RGB.

    Returns:
        (H, W) uint8.
    """
    _check_ndim("rgb", rgb, 3, np.uint8)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def farneback_flow(first_gray: np.ndarray, second_gray: np.ndarray) -> np.ndarray:
    """Dense optical flow from one frame to the next with the paper's Farneback parameters.

    Args:
        first_gray: (H, W) uint8.
        second_gray: (H, W) uint8, same shape.

    Returns:
        (H, W, 2) float32: per pixel the (dx, dy) displacement in pixels of the feature at that
        pixel of ``first_gray`` into ``second_gray`` (x right, y down).
    """
    _check_ndim("first_gray", first_gray, 2, np.uint8)
    if first_gray.shape != second_gray.shape:
        raise ShapeError(f"flow frames differ in shape: {first_gray.shape} and {second_gray.shape}")
    p = FARNEBACK
    return cv2.calcOpticalFlowFarneback(
        first_gray, second_gray, None, p["pyr_scale"], int(p["levels"]), int(p["winsize"]),
        int(p["iterations"]), int(p["poly_n"]), p["poly_sigma"], 0,
    )


def flow_channels(flow: np.ndarray) -> np.ndarray:
    """Flow vectors to the paper's three channels.

    Args:
        flow: (H, W, 2) float32 (dx, dy) in pixels.

    Returns:
        (3, H, W) float32: sin(angle), cos(angle), magnitude in pixels, where
        ``angle = atan2(dy, dx)`` in image axes (0 = right, +pi/2 = down; 0 where there is
        no motion, as ``cv2.cartToPolar`` gives). Computed as dy/|v| and dx/|v|, exactly.
    """
    _check_ndim("flow", flow, 3)
    dx, dy = flow[..., 0].astype(np.float32), flow[..., 1].astype(np.float32)
    magnitude = np.sqrt(dx * dx + dy * dy)
    moving = magnitude > 0
    safe = np.where(moving, magnitude, np.float32(1))
    sin = np.where(moving, dy / safe, np.float32(0))
    cos = np.where(moving, dx / safe, np.float32(1))
    return np.stack([sin, cos, magnitude]).astype(np.float32)


def flow_partner(index: int, frames: int) -> int:
    """The frame a frame's flow is computed against: the previous one, the next one for frame 0.

    Returns ``index`` itself for a one-frame trial (its flow is zero).
    """
    if frames < 2:
        return index
    return index - 1 if index > 0 else 1


def frame_flow(gray: np.ndarray, index: int) -> np.ndarray:
    """Flow channels of frame ``index`` of a gray sequence (paper: against the previous frame).

    Flow goes from the earlier frame to the later one: frame i > 0 uses (i-1 -> i); frame 0 uses
    (0 -> 1), the following frame instead.

    Args:
        gray: (T, H, W) uint8.
        index: 0 <= index < T.

    Returns:
        (3, H, W) float32, see :func:`flow_channels`.
    """
    _check_ndim("gray", gray, 3, np.uint8)
    partner = flow_partner(index, len(gray))
    if partner == index:
        return flow_channels(np.zeros((*gray.shape[1:], 2), np.float32))
    first, second = (partner, index) if partner < index else (index, partner)
    return flow_channels(farneback_flow(gray[first], gray[second]))


def resize_image(image: np.ndarray, size: tuple[int, int] = FULL_SIZE) -> np.ndarray:
    """Resize an image (bilinear; area averaging when shrinking).

    Args:
        image: (H, W) or (H, W, C) array.
        size: (width, height) wanted.

    Returns:
        The image at (height, width), same dtype.
    """
    h, w = image.shape[:2]
    if (w, h) == tuple(size):
        return image
    shrink = size[0] < w and size[1] < h
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def resize_labels(labels: np.ndarray, size: tuple[int, int] = FULL_SIZE) -> np.ndarray:
    """Resize a label image with nearest neighbour, so no new label values appear.

    Args:
        labels: (H, W) integer labels (e.g. uint8 0/1 liquid, 0..3 objects).
        size: (width, height) wanted.

    Returns:
        (height, width), same dtype.
    """
    _check_ndim("labels", labels, 2)
    if labels.shape[::-1] == tuple(size):
        return labels
    return cv2.resize(labels, tuple(size), interpolation=cv2.INTER_NEAREST)


def crop_window(
    liquid: np.ndarray, crop_px: int, rng: np.random.Generator,
) -> tuple[int, int]:
    """Top-left corner of a square crop around liquid.

    A liquid pixel is drawn uniformly (so regions with much liquid are drawn more often) and the
    crop is placed so it contains that pixel at a uniformly random position, clipped to the image.
    Without liquid the crop is placed uniformly at random.

    Args:
        liquid: (H, W) labels, nonzero = liquid (for sequences, their union over frames).
        crop_px: side of the crop; at most min(H, W).
        rng: random generator (seed it for reproducible crops).

    Returns:
        (top, left) in pixels.
    """
    _check_ndim("liquid", liquid, 2)
    h, w = liquid.shape
    if crop_px > min(h, w):
        raise LoaderError(f"a {crop_px}x{crop_px} crop does not fit in a {w}x{h} frame")
    ys, xs = np.nonzero(liquid)
    if ys.size == 0:
        return int(rng.integers(0, h - crop_px + 1)), int(rng.integers(0, w - crop_px + 1))
    pick = int(rng.integers(0, ys.size))
    top = int(ys[pick]) - int(rng.integers(0, crop_px))
    left = int(xs[pick]) - int(rng.integers(0, crop_px))
    return min(max(top, 0), h - crop_px), min(max(left, 0), w - crop_px)


def one_hot_objects(objects: np.ndarray) -> np.ndarray:
    """Visible-object labels to one-hot channels.

    Args:
        objects: (H, W) uint8, 0 none, 1 source, 2 target, 3 liquid.

    Returns:
        (3, H, W) float32: source, target, liquid channels (all zero where nothing is).
    """
    _check_ndim("objects", objects, 2)
    return np.stack([objects == c for c in OBJECT_CLASSES]).astype(np.float32)


def image_channels(image: npt.NDArray[np.uint8]) -> np.ndarray:
    """uint8 (H, W, 3) or (H, W) image to (C, H, W) float32 in [0, 1]."""
    scaled = image.astype(np.float32) * np.float32(1.0 / 255.0)
    return scaled[None] if scaled.ndim == 2 else np.ascontiguousarray(scaled.transpose(2, 0, 1))


INPUT_KINDS: dict[str, tuple[str, ...]] = {
    "rgb": ("rgb",), "gray": ("gray",), "flow": ("flow",), "rgb+flow": ("rgb", "flow"),
    "gray+flow": ("gray", "flow"), "objects": ("objects",),
}
"""Input name -> the images it is made of (two images can be fused early or late)."""

CHANNELS = {"rgb": 3, "gray": 1, "flow": 3, "objects": 3}
"""Channels of each image kind."""

FUSIONS = ("early", "late")


def input_channels(inputs: str, fusion: str = "early") -> int | tuple[int, int]:
    """Channels a network's input block takes.

    Args:
        inputs: a key of :data:`INPUT_KINDS`, e.g. ``"gray+flow"``.
        fusion: ``"early"`` (channels concatenated) or ``"late"`` (two inputs).

    Returns:
        An int for a single or early-fused input, a pair for late fusion (e.g. ``(1, 3)``).

    Example:
        >>> input_channels("rgb+flow"), input_channels("gray+flow", "late")
        (6, (1, 3))
    """
    from uwlpd.errors import UnknownModelError

    if inputs not in INPUT_KINDS:
        raise UnknownModelError(f"unknown inputs {inputs!r}; known: {', '.join(INPUT_KINDS)}")
    if fusion not in FUSIONS:
        raise UnknownModelError(f"unknown fusion {fusion!r}; known: {', '.join(FUSIONS)}")
    kinds = INPUT_KINDS[inputs]
    if fusion == "late":
        if len(kinds) != 2:
            two = [name for name, k in INPUT_KINDS.items() if len(k) == 2]
            raise UnknownModelError(f"late fusion needs two inputs ({', '.join(two)}), not {inputs!r}")
        return CHANNELS[kinds[0]], CHANNELS[kinds[1]]
    return sum(CHANNELS[k] for k in kinds)
