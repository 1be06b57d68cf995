"""Format v1 storage: layout, Zarr and HDF5 backends, writer, reader, catalog and queries."""

from uwlpd.meta.calibration import Calibration
from uwlpd.store.catalog import Catalog, flatten_meta
from uwlpd.store.dataset import Dataset, LazyArray, Trial, create_dataset, open_dataset
from uwlpd.store.frame_table import FrameSelection, FrameTable
from uwlpd.store.writer import DatasetWriter

__all__ = [
    "Calibration", "Catalog", "Dataset", "DatasetWriter", "FrameSelection", "FrameTable", "LazyArray", "Trial",
    "create_dataset",
    "flatten_meta", "open_dataset",
]
