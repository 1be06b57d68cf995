"""Loaders: network inputs (gray, optical flow, resizing, crops) and PyTorch datasets.

:mod:`uwlpd.loaders.inputs` needs only numpy and OpenCV; :class:`FrameDataset`,
:class:`SequenceDataset` and :class:`LoaderParams` need torch (``pip install 'uwlpd[models]'``)
and are imported on first use.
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

_LAZY = {"FrameDataset", "SequenceDataset", "LoaderParams", "TARGETS"}

__all__ = [
    "CROP_PX", "FARNEBACK", "FULL_SIZE", "INPUT_KINDS", "TARGETS", "TRACKING_SIZE", "FrameDataset",
    "LoaderParams", "SequenceDataset", "crop_window", "farneback_flow", "flow_channels", "frame_flow",
    "input_channels", "one_hot_objects", "resize_image", "resize_labels", "to_gray",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from uwlpd.loaders import datasets

        return getattr(datasets, name)
    raise AttributeError(f"module 'uwlpd.loaders' has no attribute {name!r}")
