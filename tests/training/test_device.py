"""Choosing where the networks run."""

from __future__ import annotations

import pytest
import torch

from uwlpd.errors import TrainingError
from uwlpd.training.device import resolve_device, to_device


def test_resolve_device() -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(TrainingError, match="'gpu' is not a device; use auto"):
        resolve_device("gpu")
    with pytest.raises(TrainingError, match="only cpu and cuda"):
        resolve_device("meta")
    with pytest.raises(TrainingError, match="cuda:99"):
        resolve_device("cuda:99")
    if not torch.cuda.is_available():
        with pytest.raises(TrainingError, match="no CUDA GPU"):
            resolve_device("cuda")


def test_to_device_moves_tensors_inside_batches() -> None:
    batch = {"input": (torch.zeros(2), torch.ones(3)), "label": torch.zeros(1), "ids": ["a", "b"], "n": 2}
    moved = to_device(batch, torch.device("cpu"))
    assert isinstance(moved["input"], tuple) and torch.equal(moved["input"][1], torch.ones(3))
    assert moved["ids"] == ["a", "b"] and moved["n"] == 2 and moved["label"].device.type == "cpu"
