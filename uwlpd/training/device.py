"""Where the networks run: ``auto`` (a CUDA GPU when there is one, else the CPU), or a torch device."""

from __future__ import annotations

from typing import Any

from uwlpd.errors import TrainingError, require

require("torch", "models")

import torch  # noqa: E402

DEVICE_HELP = "auto (a CUDA GPU when there is one, else the CPU), cpu, cuda or cuda:N"


def resolve_device(name: str) -> torch.device:
    """The torch device ``name`` stands for.

    Raises:
        TrainingError: not a device name, or a device this machine does not have.
    """
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, ValueError):
        raise TrainingError(f"device {name!r} is not a device; use {DEVICE_HELP}") from None
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise TrainingError(f"device {name!r}: this machine has no CUDA GPU that torch can use; use --device cpu")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise TrainingError(f"device {name!r}: there are {torch.cuda.device_count()} CUDA GPU(s)")
    elif device.type != "cpu":
        raise TrainingError(f"device {name!r}: only cpu and cuda devices are supported; use {DEVICE_HELP}")
    return device


def to_device(value: Any, device: torch.device) -> Any:
    """Tensors, and tensors inside tuples, lists and dicts, moved to ``device``; the rest as is."""
    if isinstance(value, torch.Tensor):
        return value.to(device, non_blocking=True)
    if isinstance(value, dict):
        return {k: to_device(v, device) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return type(value)(to_device(v, device) for v in value)
    return value
