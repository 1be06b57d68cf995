"""Models by name: ``build_model("lstm-fcn", inputs="gray+flow", fusion="early")``."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from uwlpd.errors import UnknownModelError, require
from uwlpd.loaders.inputs import input_channels

require("torch", "models")

from torch import nn  # noqa: E402

from uwlpd.models.fcn import FCN  # noqa: E402
from uwlpd.models.lstm_fcn import LSTMFCN  # noqa: E402
from uwlpd.models.mf_fcn import MFFCN  # noqa: E402

MODELS: dict[str, type[nn.Module]] = {"fcn": FCN, "mf-fcn": MFFCN, "lstm-fcn": LSTMFCN}
"""Model name -> class; each takes the input block's channels (int, or a pair for late fusion)."""


class ModelSpec(BaseModel):
    """Everything needed to rebuild a model (store it beside its weights).

    Attributes:
        name: a key of :data:`MODELS`.
        inputs: input type (``rgb``, ``gray``, ``flow``, ``rgb+flow``, ``gray+flow``, ``objects``).
        fusion: ``early`` (also the standard block for a single input) or ``late``.
        options: extra constructor arguments (``frames`` for the MF-FCN).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    inputs: str = "rgb"
    fusion: Literal["early", "late"] = "early"
    options: dict[str, Any] = {}


def build_model(name: str, inputs: str = "rgb", fusion: str = "early", **options: Any) -> nn.Module:
    """Build a reference network.

    Args:
        name: ``fcn``, ``mf-fcn`` or ``lstm-fcn``.
        inputs: input type; decides the input block's channels.
        fusion: ``early`` or ``late`` (late needs a two-image input such as ``gray+flow``).
        options: passed to the model's constructor (``frames=32`` for ``mf-fcn``).

    Returns:
        The model, with its :class:`ModelSpec` as ``model.spec``.

    Raises:
        UnknownModelError: unknown name, inputs or fusion.

    Example:
        >>> count_parameters(build_model("fcn"))
        414336
    """
    if name not in MODELS:
        raise UnknownModelError(f"unknown model {name!r}; known: {', '.join(MODELS)}")
    channels = input_channels(inputs, fusion)
    model = MODELS[name](channels, **options)
    model.spec = ModelSpec(name=name, inputs=inputs, fusion=fusion, options=options)  # type: ignore[assignment]
    return model


def build_from_spec(spec: ModelSpec | dict[str, Any]) -> nn.Module:
    """Rebuild a model from its :class:`ModelSpec` (or the spec's dict)."""
    s = spec if isinstance(spec, ModelSpec) else ModelSpec.model_validate(spec)
    return build_model(s.name, s.inputs, s.fusion, **s.options)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
