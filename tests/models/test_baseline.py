"""The optical-flow baseline on tiny hand-made cases, step by step and whole."""

from __future__ import annotations

import numpy as np

from uwlpd.models.baseline import (
    BaselineParams,
    baseline_confidence,
    baseline_from_frames,
    depth_mask,
    temporal_or,
    vertical_mean,
)


def test_temporal_or_is_a_centred_max_of_5() -> None:
    frames = np.zeros((9, 1, 1), np.float32)
    frames[4] = 2.0
    frames[0] = 1.0
    out = temporal_or(frames, 5)[:, 0, 0]
    # Frame t covers t-2..t+2: the spike at 4 reaches 2..6; the 1 at frame 0 reaches 0..2.
    np.testing.assert_array_equal(out, [1, 1, 2, 2, 2, 2, 2, 0, 0])


def test_vertical_mean_is_12_high_1_wide() -> None:
    image = np.zeros((30, 3), np.float32)
    image[15, 1] = 12.0
    out = vertical_mean(image)
    # Output row y averages rows y-6 .. y+5, so the pixel at row 15 reaches rows 10..21, value 1.
    assert np.array_equal(np.nonzero(out[:, 1])[0], np.arange(10, 22))
    np.testing.assert_allclose(out[10:22, 1], 1.0)
    assert not out[:, [0, 2]].any()


def test_depth_mask() -> None:
    depth = np.full((40, 40), 2000, np.uint16)
    depth[6:31, 6:31] = 800  # a near object, 25x25
    depth[18, 18] = 0  # no reading inside it: not near, but the closing fills it
    depth[37, 37] = 500  # a near speck: removed by the opening
    mask = depth_mask(depth)
    expected = np.zeros((40, 40), np.uint8)
    expected[6:31, 6:31] = 1
    np.testing.assert_array_equal(mask, expected)


def scene() -> tuple[np.ndarray, np.ndarray]:
    """Flow magnitudes (T=9, 60x40) and depth: frames 3-4 have
    a stream 6 px wide, rows 10-39, cols 8-13, magnitude 2, near (0.8 m);
    a speck (1 px, magnitude 5) at (50, 30), near;  a 4x4 blob (magnitude 3) at rows 50-53, cols 2-5, near;
    a wide moving patch (magnitude 4) at rows 5-24, cols 25-36, far (2 m).
    """
    magnitude = np.zeros((9, 60, 40), np.float32)
    depth = np.full((9, 60, 40), 2000, np.uint16)
    depth[:, :, :24] = 800
    depth[:, 45:, :] = 800
    for t in (3, 4):
        magnitude[t, 10:40, 8:14] = 2.0
        magnitude[t, 50, 30] = 5.0
        magnitude[t, 50:54, 2:6] = 3.0
        magnitude[t, 5:25, 25:37] = 4.0
    return magnitude, depth


def test_baseline_keeps_the_stream_only() -> None:
    magnitude, depth = scene()
    out = baseline_confidence(magnitude, depth)
    assert out.dtype == np.float32 and out.shape == magnitude.shape
    assert out.min() >= 0 and out.max() <= 1
    # The stream survives on frames 1..6 (temporal OR of 3-4 over t-2..t+2) with its peak scaled to 1.
    for t in range(1, 7):
        assert out[t].max() == 1.0 and out[t, 20:30, 9:13].min() > 0.5
    # Frames 0, 7, 8 see no motion: all zero.
    assert not out[[0, 7, 8]].any()
    # Only the stream is left, spread by step 9's 12x1 filter to rows 10-6 .. 39+6. Removed: the far
    # patch (depth mask), the speck (step 1's erosion), the 4x4 blob (steps 4-8: dilate 7 -> 10x10,
    # erode 11 -> nothing, so B is 0 there).
    rows, cols = np.nonzero(out.max(axis=0))
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (5, 45, 8, 13)


def test_without_depth_mask_the_far_patch_stays() -> None:
    magnitude, _ = scene()
    out = baseline_confidence(magnitude, None)
    assert out[3, 10:20, 28:34].min() > 0


def test_sequence_normalisation() -> None:
    magnitude, depth = scene()
    magnitude[4] *= 0.5
    per_sequence = baseline_confidence(magnitude, depth, BaselineParams(normalize="sequence"))
    assert per_sequence.max() == 1.0
    assert per_sequence[1].max() == 1.0 and per_sequence[6].max() < 1.0  # frame 6 only sees frame 4


def test_from_frames_detects_moving_texture() -> None:
    rng = np.random.default_rng(0)
    import cv2

    texture = cv2.GaussianBlur(rng.integers(0, 256, (60, 80)).astype(np.uint8), (5, 5), 1.5)
    gray = np.repeat(texture[None], 4, axis=0)
    for t in range(4):  # a 16 px wide band slides down 3 px a frame
        gray[t, :, 30:46] = np.roll(texture[:, 30:46], 3 * t, axis=0)
    out = baseline_from_frames(gray, None)
    assert out.shape == gray.shape
    assert out[2, 15:45, 32:44].mean() > 5 * out[2, 15:45, :20].mean()
