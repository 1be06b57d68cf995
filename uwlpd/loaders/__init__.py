"""Loaders: network inputs (gray, optical flow, resizing, crops), PyTorch datasets, the flow cache.

:mod:`uwlpd.loaders.inputs` needs only numpy and OpenCV; :class:`FrameDataset`,
:class:`SequenceDataset` and :class:`LoaderParams` need torch (``pip install 'uwlpd[models]'``)
and are imported on first use, as are the flow cache (:mod:`uwlpd.loaders.flowcache`:
``precompute_flow``, ``cached_flow``) and ``select_trials``.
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
    "FrameDataset": "datasets", "SequenceDataset": "datasets", "LoaderParams": "datasets", "TARGETS": "datasets",
    "FLOW_CACHE": "flowcache", "cached_flow": "flowcache", "precompute_flow": "flowcache",
    "select_trials": "selection",
}

__all__ = [
    "CROP_PX", "FARNEBACK", "FLOW_CACHE", "FULL_SIZE", "INPUT_KINDS", "TARGETS", "TRACKING_SIZE",
    "FrameDataset", "LoaderParams", "SequenceDataset", "cached_flow", "crop_window", "farneback_flow",
    "flow_channels", "frame_flow", "input_channels", "one_hot_objects", "precompute_flow", "resize_image",
    "resize_labels", "select_trials", "to_gray",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"uwlpd.loaders.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'uwlpd.loaders' has no attribute {name!r}")
