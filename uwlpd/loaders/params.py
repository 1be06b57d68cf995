"""What the paper's loaders produce (:class:`LoaderParams`); needs no torch."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import ConfigDict, Field, field_validator, model_validator

from uwlpd.loaders import inputs as I
from uwlpd.loaders.transforms import Transform, paper_fields, paper_transform
from uwlpd.meta.base import ParamsModel

LABELS = {"liquid": "labels/liquid", "liquid_all": "labels/liquid_all"}
"""Label name -> label array: visible liquid (detection), all liquid (tracking; sim only)."""

class LoaderParams(ParamsModel):
    """What the paper's loaders produce.

    Attributes:
        inputs: ``rgb``, ``gray``, ``flow``, ``rgb+flow``, ``gray+flow`` or ``objects``
            (one-hot visible objects, simulated data).
        fusion: ``early`` (two images' channels concatenated) or ``late`` (a pair of tensors).
        label: ``liquid`` (visible) or ``liquid_all`` (incl. occluded; simulated data): which
            label array the ``label`` of a sample is. (Called ``target`` before; that name is
            refused with a message saying so.)
        size: (width, height) frames are resized to before anything else; labels nearest.
        crop_px: side of a square crop around liquid (pre-training), or None for full frames.
        seed: seed of the crops; a sample's crop depends only on (seed, epoch, index).
        flow_cache: ``auto`` reads a trial's ``cache/flow`` when it matches ``size`` (see
            :mod:`uwlpd.loaders.flowcache`) and computes flow otherwise; ``require`` refuses a
            trial without a matching cache; ``ignore`` always computes.
        ignore_invalid: samples carry ``valid`` (1 where the thermal camera sees the pixel) and
            the training loss leaves out the pixels where it is 0. Default False: the paper's
            loss counts every pixel. Needs ``labels/valid`` (robot trials).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "loader parameters"

    inputs: str = "rgb"
    fusion: Literal["early", "late"] = "early"
    label: Literal["liquid", "liquid_all"] = "liquid"
    size: tuple[int, int] = Field(default=I.FULL_SIZE)
    crop_px: int | None = Field(default=None, gt=0)
    seed: int = 0
    flow_cache: Literal["auto", "require", "ignore"] = "auto"
    ignore_invalid: bool = False

    @model_validator(mode="before")
    @classmethod
    def _old_target_name(cls, data: Any) -> Any:
        if isinstance(data, dict) and "target" in data:
            raise ValueError(f"'target' is now called 'label' (label={data['target']!r})")
        return data

    @field_validator("inputs")
    @classmethod
    def _known_inputs(cls, value: str) -> str:
        if value not in I.INPUT_KINDS:
            raise ValueError(f"unknown inputs {value!r}; known: {', '.join(I.INPUT_KINDS)}")
        return value

    @field_validator("size")
    @classmethod
    def _positive_size(cls, value: tuple[int, int]) -> tuple[int, int]:
        if min(value) < 1:
            raise ValueError(f"size must be positive (width, height), got {value}")
        return value

    @model_validator(mode="after")
    def _fusable(self) -> LoaderParams:
        if self.fusion == "late" and len(I.INPUT_KINDS[self.inputs]) != 2:
            raise ValueError(f"late fusion needs two inputs (rgb+flow, gray+flow), not {self.inputs!r}")
        return self

    @property
    def fields(self) -> tuple[str, ...]:
        """The fields the inputs and label are made from."""
        return paper_fields(self.inputs, self.label, self.ignore_invalid)

    def transform(self) -> Transform:
        """Resize, crop (``crop_px``) and the network input (:func:`~uwlpd.loaders.transforms.paper_transform`)."""
        return paper_transform(self.inputs, self.fusion, self.label, self.size, self.crop_px)
