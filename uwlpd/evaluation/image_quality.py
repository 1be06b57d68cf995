"""Image fidelity of stored color against the frames written: PSNR and SSIM.

SSIM is Wang, Bovik, Sheikh and Simoncelli (2004), "Image quality assessment: from error visibility to
structural similarity": local means, variances and covariance under an 11x11 Gaussian window of sigma 1.5
(truncated at 3.5 sigma), ``C1 = (0.01 L)^2``, ``C2 = (0.03 L)^2``, the mean of the SSIM map over the pixels
whose window lies inside the image, averaged over channels. It equals
``skimage.metrics.structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
data_range=L, channel_axis=-1)`` (tests/evaluation/test_image_quality.py).
"""

from __future__ import annotations

import cv2
import numpy as np

SSIM_SIGMA = 1.5
SSIM_RADIUS = 5
"""Gaussian window: sigma 1.5 px, 11x11 (radius int(3.5 * 1.5 + 0.5) = 5)."""
SSIM_K1, SSIM_K2 = 0.01, 0.03


def psnr_db(reference: np.ndarray, test: np.ndarray, data_range: float = 255.0) -> float:
    """Peak signal-to-noise ratio of ``test`` against ``reference``, dB (``inf`` when equal)."""
    if reference.shape != test.shape:
        raise ValueError(f"psnr of images of shapes {reference.shape} and {test.shape}")
    mse = float(np.mean((reference.astype(np.float64) - test.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(data_range**2 / mse))


def _window_mean(image: np.ndarray) -> np.ndarray:
    size = 2 * SSIM_RADIUS + 1
    out: np.ndarray = cv2.GaussianBlur(image, (size, size), SSIM_SIGMA, sigmaY=SSIM_SIGMA,
                                       borderType=cv2.BORDER_REFLECT)
    return out


def ssim(reference: np.ndarray, test: np.ndarray, data_range: float = 255.0) -> float:
    """Mean structural similarity of two ``(H, W)`` or ``(H, W, C)`` images (Gaussian window; see module).

    Raises:
        ValueError: shapes differ, or an image is smaller than the 11x11 window.
    """
    if reference.shape != test.shape:
        raise ValueError(f"ssim of images of shapes {reference.shape} and {test.shape}")
    if min(reference.shape[:2]) < 2 * SSIM_RADIUS + 1:
        raise ValueError(f"ssim needs images of at least 11x11 pixels, not {reference.shape[:2]}")
    a = reference.astype(np.float64)
    b = test.astype(np.float64)
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    c1, c2 = (SSIM_K1 * data_range) ** 2, (SSIM_K2 * data_range) ** 2
    values = []
    for ch in range(a.shape[2]):
        x, y = np.ascontiguousarray(a[..., ch]), np.ascontiguousarray(b[..., ch])
        mx, my = _window_mean(x), _window_mean(y)
        vx = _window_mean(x * x) - mx * mx
        vy = _window_mean(y * y) - my * my
        cxy = _window_mean(x * y) - mx * my
        ssim_map = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        r = SSIM_RADIUS
        values.append(float(ssim_map[r:-r, r:-r].mean()))
    return float(np.mean(values))
