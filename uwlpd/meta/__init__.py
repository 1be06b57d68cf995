"""Metadata models (pydantic v2), the format version and JSON Schema export."""

from uwlpd.meta.base import ID_PATTERN, StrictModel, check_id, validate_model
from uwlpd.meta.calibration import BoardSpec, Calibration, CalibrationMeta, CalibrationReport, LensMeta
from uwlpd.meta.color_codec import LOSSLESS, ColorCodec, parse_color_codec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.radiometry import CENTIKELVIN, PRESETS, RELATIVE, ThermalRadiometry, parse_radiometry
from uwlpd.meta.trial import (
    CameraModel,
    InputDigest,
    Provenance,
    Quality,
    RobotTrialMeta,
    RobotVariables,
    SimTrialMeta,
    SimVariables,
    TrialMeta,
    parse_trial_meta,
    variable_names,
)
from uwlpd.meta.version import FORMAT_VERSION, check_format_version

__all__ = [
    "CENTIKELVIN",
    "FORMAT_VERSION",
    "ID_PATTERN",
    "LOSSLESS",
    "PRESETS",
    "RELATIVE",
    "BoardSpec",
    "Calibration",
    "CalibrationMeta",
    "CalibrationReport",
    "CameraModel",
    "ColorCodec",
    "DatasetInfo",
    "InputDigest",
    "LensMeta",
    "Provenance",
    "Quality",
    "RobotTrialMeta",
    "RobotVariables",
    "SimTrialMeta",
    "SimVariables",
    "StrictModel",
    "ThermalRadiometry",
    "TrialMeta",
    "check_format_version",
    "check_id",
    "parse_color_codec",
    "parse_radiometry",
    "parse_trial_meta",
    "validate_model",
    "variable_names",
]
