"""Transforms of field samples: resize, crops around liquid, and the paper's network inputs.

A transform is a callable ``transform(sample, rng) -> sample`` on the dicts a
:class:`~uwlpd.loaders.FieldDataset` serves (:mod:`uwlpd.loaders.fields`): ``rng`` is a
:class:`numpy.random.Generator` seeded from (seed, epoch, sample index), so random transforms are
reproducible. Transforms work on frames (``color`` (H, W, 3)) and on windows (``color``
(T, H, W, 3)) alike. :class:`Compose` chains them; :func:`paper_transform` is what the paper's
networks train on (:class:`~uwlpd.loaders.FrameDataset`, :class:`~uwlpd.loaders.SequenceDataset`).

Which fields a transform touches:

- color-space images: ``color``, ``depth``, ``thermal``, ``liquid``, ``liquid_all``,
  ``objects``, ``valid`` (and ``flow``, which is only checked: its size is set by ``flow_size``);
- ``K`` follows resizes and crops; ``thermal_raw``, ``thermal_counts``, ``time``, ``time_s``,
  ``trial`` and ``frame`` pass through unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from uwlpd.errors import LoaderError
from uwlpd.loaders import inputs as I

Sample = dict[str, Any]


class Transform(Protocol):
    """``transform(sample, rng) -> sample``."""

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample: ...


SMOOTH = ("color", "thermal")
"""Color-space fields resized bilinearly (area when shrinking)."""

NEAREST = ("depth", "liquid", "liquid_all", "objects", "valid")
"""Color-space fields resized with nearest neighbour (labels; depth keeps its NaN holes)."""

_FRAME_NDIM = {"color": 3, "flow": 3}


def per_frame(name: str, array: np.ndarray, fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """``fn`` applied to one frame of field ``name``, or to each frame of a window of them."""
    if array.ndim == _FRAME_NDIM.get(name, 2):
        return fn(array)
    return np.stack([fn(a) for a in array])


def _frame_hw(sample: Sample) -> tuple[int, int] | None:
    for name in (*SMOOTH, *NEAREST):
        if name in sample:
            array = sample[name]
            nd = _FRAME_NDIM.get(name, 2)
            return int(array.shape[array.ndim - nd]), int(array.shape[array.ndim - nd + 1])
    return None


class Compose:
    """Transforms applied in order."""

    def __init__(self, transforms: Sequence[Transform]) -> None:
        self.transforms = list(transforms)

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        for transform in self.transforms:
            sample = transform(sample, rng)
        return sample


class Resize:
    """Color-space fields to ``size`` (width, height): :data:`SMOOTH` ones bilinear (area when
    shrinking, :func:`~uwlpd.loaders.inputs.resize_image`), :data:`NEAREST` ones nearest; ``K``
    is scaled to match (pixel centres kept: ``c' = (c + 0.5) * s - 0.5``).

    Raises:
        LoaderError: the sample holds ``flow`` of another size (read it at ``flow_size=size``).
    """

    def __init__(self, size: tuple[int, int]) -> None:
        self.size = (int(size[0]), int(size[1]))

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        hw = _frame_hw(sample)
        out = dict(sample)
        for name in SMOOTH:
            if name in out:
                out[name] = per_frame(name, out[name], lambda a: I.resize_image(a, self.size))
        for name in NEAREST:
            if name in out:
                out[name] = per_frame(name, out[name], lambda a: I.resize_labels(a, self.size))
        if "flow" in out and tuple(out["flow"].shape[-2:-4:-1]) != self.size:
            w, h = out["flow"].shape[-2], out["flow"].shape[-3]
            raise LoaderError(f"flow was read at {w}x{h}, not {self.size[0]}x{self.size[1]}: read it at "
                              f"flow_size={self.size} (flow magnitudes are pixels of the size it was computed at)")
        if "K" in out and hw is not None:
            sx, sy = self.size[0] / hw[1], self.size[1] / hw[0]
            k = np.array(out["K"], np.float64)
            k[0, 0], k[0, 2] = k[0, 0] * sx, (k[0, 2] + 0.5) * sx - 0.5
            k[1, 1], k[1, 2] = k[1, 1] * sy, (k[1, 2] + 0.5) * sy - 0.5
            out["K"] = k.astype(np.float32)
        return out


class CropAroundLiquid:
    """A square crop of side ``crop_px`` around liquid (:func:`~uwlpd.loaders.inputs.crop_window`),
    the same for every frame of a window (around the liquid of any of them), applied to every
    color-space field and to ``flow``; ``K``'s principal point moves with it.

    Args:
        crop_px: side of the crop, px.
        label: the field whose nonzero pixels are liquid.
    """

    def __init__(self, crop_px: int, label: str = "liquid") -> None:
        self.crop_px, self.label = int(crop_px), label

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        if self.label not in sample:
            raise LoaderError(f"a crop around liquid needs the field {self.label!r} in the sample")
        liquid = sample[self.label]
        union = liquid if liquid.ndim == 2 else liquid.max(axis=0)
        top, left = I.crop_window(union, self.crop_px, rng)
        rows, cols = slice(top, top + self.crop_px), slice(left, left + self.crop_px)
        out = dict(sample)
        for name in (*SMOOTH, *NEAREST, "flow"):
            if name in out:
                nd = _FRAME_NDIM.get(name, 2)
                index = (Ellipsis, rows, cols) + ((slice(None),) if nd == 3 else ())
                out[name] = out[name][index]
        if "K" in out:
            k = np.array(out["K"], np.float32)
            k[0, 2], k[1, 2] = k[0, 2] - left, k[1, 2] - top
            out["K"] = k
        return out


class PaperInputs:
    """The paper's network input and label from resized (and maybe cropped) fields.

    ``inputs`` names the images (:data:`~uwlpd.loaders.inputs.INPUT_KINDS`): ``rgb`` and ``gray``
    (ITU-R BT.601) from ``color`` scaled to [0, 1], ``flow`` its three channels, ``objects``
    one-hot from ``objects``. Early fusion concatenates their channels, late fusion keeps a pair.

    Returns:
        ``input``: float32 tensor (C, H, W) — (T, C, H, W) for windows — or a pair of them;
        ``label``: int64 tensor (H, W) / (T, H, W) from the ``label`` field; ``valid`` uint8
        tensor of the same shape when the sample has it; ``trial`` and ``frame`` as given.
        Other fields are dropped.
    """

    def __init__(self, inputs: str, fusion: str = "early", label: str = "liquid") -> None:
        self.kinds, self.fusion, self.label = I.INPUT_KINDS[inputs], fusion, label

    def _image(self, kind: str, sample: Sample) -> np.ndarray:
        if kind == "rgb":
            return per_frame("color", sample["color"], I.image_channels)
        if kind == "gray":
            return per_frame("color", sample["color"], lambda c: I.image_channels(I.to_gray(c)))
        if kind == "flow":
            flow: np.ndarray = sample["flow"]
            return np.ascontiguousarray(np.moveaxis(flow.astype(np.float32, copy=False), -1, -3))
        return per_frame("objects", sample["objects"], I.one_hot_objects)

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        import torch

        tensors = [torch.from_numpy(np.ascontiguousarray(self._image(k, sample))) for k in self.kinds]
        fused: torch.Tensor | tuple[torch.Tensor, ...]
        channel_axis = -3
        fused = tuple(tensors) if self.fusion == "late" and len(tensors) == 2 else torch.cat(tensors, channel_axis)
        out: Sample = {"input": fused, "label": torch.from_numpy(sample[self.label].astype(np.int64))}
        if "valid" in sample:
            out["valid"] = torch.from_numpy(np.ascontiguousarray(sample["valid"]))
        out.update({k: sample[k] for k in ("trial", "frame") if k in sample})
        return out


def paper_fields(inputs: str, label: str, valid: bool = False) -> tuple[str, ...]:
    """The fields :class:`PaperInputs` needs for ``inputs`` and ``label`` (plus ``valid``)."""
    kinds = I.INPUT_KINDS[inputs]
    fields = ["color"] if {"rgb", "gray"} & set(kinds) else []
    fields += [k for k in ("flow", "objects") if k in kinds]
    return (*fields, label, *(["valid"] if valid else []))


def paper_transform(inputs: str, fusion: str, label: str, size: tuple[int, int],
                    crop_px: int | None = None) -> Compose:
    """Resize to ``size``, crop around ``label`` (if ``crop_px``), then :class:`PaperInputs`."""
    steps: list[Transform] = [Resize(size)]
    if crop_px is not None:
        steps.append(CropAroundLiquid(crop_px, label))
    steps.append(PaperInputs(inputs, fusion, label))
    return Compose(steps)
