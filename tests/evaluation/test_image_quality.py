"""PSNR and SSIM of stored color, checked against scikit-image and cases worked by hand."""

from __future__ import annotations

import glob
from pathlib import Path

import cv2
import numpy as np
import pytest

from uwlpd.evaluation.image_quality import psnr_db, ssim


def test_psnr_by_hand() -> None:
    a = np.zeros((4, 4), np.uint8)
    b = a.copy()
    b[0, 0] = 16  # mse = 256 / 16 = 16 -> 10 log10(255^2 / 16)
    assert psnr_db(a, b) == pytest.approx(10 * np.log10(255**2 / 16))
    assert psnr_db(a, a) == float("inf")


def test_ssim_by_hand() -> None:
    flat = np.full((20, 20), 100, np.uint8)
    assert ssim(flat, flat) == pytest.approx(1.0)
    # both flat: every window has zero variance, so SSIM = (2 mx my + C1) / (mx^2 + my^2 + C1)
    other = np.full((20, 20), 110, np.uint8)
    c1 = (0.01 * 255) ** 2
    assert ssim(flat, other) == pytest.approx((2 * 100 * 110 + c1) / (100**2 + 110**2 + c1))
    with pytest.raises(ValueError, match="11x11"):
        ssim(flat[:10, :10], flat[:10, :10])


def real_pairs(shared_data: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    paths = sorted(glob.glob(str(shared_data / "rgbd-primesense" / "color" / "*.jpg")))
    if not paths:
        pytest.skip("no ../shared/data/rgbd-primesense")
    frames = [cv2.cvtColor(cv2.imread(p), cv2.COLOR_BGR2RGB) for p in paths[:2]]
    jpeg = [cv2.imdecode(cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 40])[1], cv2.IMREAD_COLOR) for f in frames]
    return [*zip(frames, jpeg, strict=True), (frames[0], frames[1])]


def test_ssim_matches_scikit_image(shared_data: Path) -> None:
    metrics = pytest.importorskip("skimage.metrics")
    rng = np.random.default_rng(0)
    noisy = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    pairs = [(noisy, np.clip(noisy.astype(int) + rng.integers(-30, 30, noisy.shape), 0, 255).astype(np.uint8)),
             (noisy[..., 0], noisy[..., 1])]
    pairs += real_pairs(shared_data)
    for a, b in pairs:
        expected = metrics.structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                                 data_range=255, channel_axis=-1 if a.ndim == 3 else None)
        assert ssim(a, b) == pytest.approx(expected, abs=1e-6)
        assert psnr_db(a, b) == pytest.approx(metrics.peak_signal_noise_ratio(a, b, data_range=255))
