"""Loaders: named fields of frames, transforms (the paper's inputs among them), PyTorch datasets.

:class:`FieldDataset` / :class:`FieldSequenceDataset` serve the fields you pick
(:data:`FIELDS`: color, depth in metres, thermal in kelvin, labels, valid, time, intrinsics);
:mod:`uwlpd.loaders.transforms` resizes, crops and builds the paper's network inputs, which
:class:`FrameDataset` / :class:`SequenceDataset` (:class:`LoaderParams`) serve. See docs/loaders.md.

:mod:`uwlpd.loaders.inputs` needs only numpy and OpenCV; the datasets need torch
(``pip install 'uwlpd[models]'``) and, like the fields, transforms, flow cache
(:mod:`uwlpd.loaders.flowcache`) and ``select_trials``, are imported on first use.
"""

from __future__ import annotations

from typing import Any

from uwlpd.loaders.inputs import (
    CROP_PX,
    FARNEBACK,
    FULL_SIZE,
    INPUT_KINDS,
    TRACKING_SIZE,
    crop_window,
    farneback_flow,
    flow_channels,
    frame_flow,
    input_channels,
    one_hot_objects,
    resize_image,
    resize_labels,
    to_gray,
)

_LAZY = {
    "FrameDataset": "datasets", "SequenceDataset": "datasets", "LoaderParams": "params", "LABELS": "params",
    "FieldDataset": "datasets", "FieldSequenceDataset": "datasets", "paper_window": "datasets",
    "FIELDS": "fields", "read_fields": "fields",
    "Compose": "transforms", "CropAroundLiquid": "transforms", "PaperInputs": "transforms", "Resize": "transforms",
    "paper_transform": "transforms",
    "FLOW_CACHE": "flowcache", "cached_flow": "flowcache", "precompute_flow": "flowcache",
    "select_trials": "selection",
}

__all__ = [
    "CROP_PX", "FARNEBACK", "FIELDS", "FLOW_CACHE", "FULL_SIZE", "INPUT_KINDS", "LABELS", "TRACKING_SIZE",
    "Compose", "CropAroundLiquid", "FieldDataset", "FieldSequenceDataset", "FrameDataset", "LoaderParams",
    "PaperInputs", "Resize", "SequenceDataset", "cached_flow", "crop_window", "farneback_flow",
    "flow_channels", "frame_flow", "input_channels", "one_hot_objects", "paper_transform", "paper_window",
    "precompute_flow", "read_fields", "resize_image", "resize_labels", "select_trials", "to_gray",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"uwlpd.loaders.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'uwlpd.loaders' has no attribute {name!r}")
