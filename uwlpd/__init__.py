"""uwlpd: reference toolkit and data format of the UW Liquid Pouring Dataset.

The library logs through :mod:`logging` (loggers named after their modules, under ``uwlpd``)
and prints nothing unless the application asks: ``logging.basicConfig(level=logging.INFO)`` or
``uwlpd -v`` shows what it does.
"""

__version__ = "0.1.0"

import logging as _logging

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
from uwlpd.progress import Progress, ProgressEvent
from uwlpd.store import Dataset, DatasetWriter, Trial, create_dataset, open_dataset

_logging.getLogger(__name__).addHandler(_logging.NullHandler())

__all__ = [
    "FORMAT_VERSION", "Calibration", "CalibrationMeta", "Dataset", "DatasetInfo", "DatasetWriter", "Progress",
    "ProgressEvent", "RobotTrialMeta", "SimTrialMeta", "ThermalRadiometry", "Trial", "UwlpdError", "__version__",
    "create_dataset", "open_dataset", "parse_trial_meta",
]
