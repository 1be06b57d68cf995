"""Thermal-to-color calibration: checkerboard corners, SVD affine fit, registration."""

from uwlpd.calib.calibrate import CalibrationParams, CalibrationResult, calibrate, calibrate_path
from uwlpd.calib.fit import apply_affine, fit_affine
from uwlpd.calib.register import register, valid_mask

__all__ = ["CalibrationParams", "CalibrationResult", "apply_affine", "calibrate", "calibrate_path",
           "fit_affine", "register", "valid_mask"]
