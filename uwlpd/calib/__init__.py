"""Thermal-to-color calibration: checkerboard corners, lens models, the SVD fit, registration."""

from uwlpd.calib.calibrate import CalibrationParams, calibrate, calibrate_path, load_calibration, save_calibration
from uwlpd.calib.fit import apply_affine, fit_affine, fit_homography
from uwlpd.calib.register import register, valid_mask
from uwlpd.meta.calibration import Calibration

__all__ = ["Calibration", "CalibrationParams", "apply_affine", "calibrate", "calibrate_path", "fit_affine",
           "fit_homography", "load_calibration", "register", "save_calibration", "valid_mask"]
