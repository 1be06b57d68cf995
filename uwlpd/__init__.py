"""uwlpd: reference toolkit and data format of the UW Liquid Pouring Dataset."""

__version__ = "0.1.0"

from uwlpd.errors import UwlpdError
from uwlpd.meta import (
    FORMAT_VERSION,
    Calibration,
    CalibrationMeta,
    DatasetInfo,
    RobotTrialMeta,
    SimTrialMeta,
    ThermalRadiometry,
    parse_trial_meta,
)
from uwlpd.store import Dataset, DatasetWriter, Trial, create_dataset, open_dataset

__all__ = [
    "FORMAT_VERSION", "Calibration", "CalibrationMeta", "Dataset", "DatasetInfo", "DatasetWriter", "RobotTrialMeta",
    "SimTrialMeta", "ThermalRadiometry", "Trial", "UwlpdError", "__version__", "create_dataset", "open_dataset",
    "parse_trial_meta",
]
