"""A few training steps of an FCN on a tiny generated dataset lower the loss."""

from __future__ import annotations

from pathlib import Path

import torch
from torch.utils.data import DataLoader

from uwlpd.loaders import FrameDataset
from uwlpd.models import build_model, liquid_loss

from ..loaders.conftest import SIZE, make_dataset


def test_fcn_loss_goes_down(tmp_path: Path) -> None:
    torch.manual_seed(0)
    path = make_dataset(tmp_path / "ds.zarr", robot=2, sim=0, frames=4)
    data = FrameDataset(path, inputs="gray+flow", size=SIZE)
    batch = next(iter(DataLoader(data, batch_size=4, shuffle=False)))
    model = build_model("fcn", inputs="gray+flow")
    # lr 1e-3 instead of the paper's 1e-4: at 1e-4 fifteen steps barely move a fresh network, and
    # the test is about the wiring (loader -> model -> weighted loss -> Adam), not the recipe.
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(15):
        optimiser.zero_grad()
        loss = liquid_loss(model(batch["input"]), batch["label"])
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0], losses
