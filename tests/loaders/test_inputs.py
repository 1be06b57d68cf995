"""Input transforms: gray, flow channels on a known translation, nearest resize, seeded crops."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uwlpd.errors import LoaderError, ShapeError
from uwlpd.loaders import (
    crop_window,
    flow_channels,
    frame_flow,
    input_channels,
    one_hot_objects,
    resize_image,
    resize_labels,
    to_gray,
)


def texture(height: int = 120, width: int = 160, seed: int = 0) -> np.ndarray:
    noise = np.random.default_rng(seed).integers(0, 256, (height, width)).astype(np.uint8)
    return cv2.GaussianBlur(noise, (7, 7), 2.0)


def test_gray() -> None:
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 255  # pure red: BT.601 luma 0.299 * 255 = 76
    gray = to_gray(rgb)
    assert gray.shape == (4, 5) and gray.dtype == np.uint8 and int(gray[0, 0]) == 76
    with pytest.raises(ShapeError):
        to_gray(np.zeros((4, 5), np.uint8))


@pytest.mark.parametrize(("dx", "dy", "sin", "cos"), [(2, 0, 0.0, 1.0), (0, 2, 1.0, 0.0), (-2, 0, 0.0, -1.0)])
def test_flow_of_a_two_pixel_shift(dx: int, dy: int, sin: float, cos: float) -> None:
    first = texture()
    second = np.roll(first, (dy, dx), axis=(0, 1))
    gray = np.stack([first, second])
    for index in (0, 1):  # frame 0 uses the following frame: the same motion, 0 -> 1
        channels = frame_flow(gray, index)
        assert channels.shape == (3, 120, 160) and channels.dtype == np.float32
        inner = channels[:, 20:-20, 20:-20]
        assert np.median(inner[2]) == pytest.approx(2.0, abs=0.1)  # magnitude, pixels
        assert np.median(inner[0]) == pytest.approx(sin, abs=0.05)
        assert np.median(inner[1]) == pytest.approx(cos, abs=0.05)


def test_flow_channels_by_hand() -> None:
    flow = np.array([[[3.0, 4.0], [0.0, 0.0]]], np.float32)  # (1, 2, 2): a (3, 4) vector and none
    ch = flow_channels(flow)
    np.testing.assert_allclose(ch[:, 0, 0], [0.8, 0.6, 5.0], rtol=1e-4)
    np.testing.assert_allclose(ch[:, 0, 1], [0.0, 1.0, 0.0], atol=1e-6)


def test_single_frame_has_zero_flow() -> None:
    channels = frame_flow(texture()[None], 0)
    assert not channels[[0, 2]].any() and (channels[1] == 1).all()  # sin 0, cos 1, magnitude 0


def test_resize_labels_is_nearest() -> None:
    labels = np.array([[0, 1], [3, 2]], np.uint8)
    up = resize_labels(labels, (4, 4))
    np.testing.assert_array_equal(up, np.kron(labels, np.ones((2, 2), np.uint8)))
    rng = np.random.default_rng(0)
    big = rng.choice(np.array([0, 1, 3], np.uint8), (480, 640))
    small = resize_labels(big, (400, 300))
    assert small.shape == (300, 400) and set(np.unique(small)) <= {0, 1, 3}
    image = resize_image(np.zeros((480, 640, 3), np.uint8))
    assert image.shape == (300, 400, 3)


def test_crops_are_seeded_and_contain_liquid() -> None:
    liquid = np.zeros((300, 400), np.uint8)
    liquid[250:260, 380:390] = 1  # near the bottom-right corner: the crop is clipped to the image
    windows = [crop_window(liquid, 160, np.random.default_rng([7, 0, i])) for i in range(20)]
    again = [crop_window(liquid, 160, np.random.default_rng([7, 0, i])) for i in range(20)]
    assert windows == again
    for top, left in windows:
        assert 0 <= top <= 140 and 0 <= left <= 240
        assert liquid[top:top + 160, left:left + 160].any()
    assert len(set(windows)) > 1
    empty = crop_window(np.zeros((300, 400), np.uint8), 160, np.random.default_rng(0))
    assert 0 <= empty[0] <= 140 and 0 <= empty[1] <= 240
    with pytest.raises(LoaderError):
        crop_window(np.zeros((100, 400), np.uint8), 160, np.random.default_rng(0))


def test_one_hot_and_channels() -> None:
    objects = np.array([[0, 1], [2, 3]], np.uint8)
    hot = one_hot_objects(objects)
    assert hot.shape == (3, 2, 2) and hot.sum(axis=0).tolist() == [[0, 1], [1, 1]]
    assert hot[2, 1, 1] == 1.0
    assert input_channels("gray+flow") == 4 and input_channels("rgb+flow", "late") == (3, 3)
