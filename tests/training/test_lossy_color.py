"""Training reads a dataset whose color is stored as JPEG, in DataLoader worker processes too."""

from __future__ import annotations

import math
from pathlib import Path

import uwlpd
from uwlpd.store.convert import convert_dataset
from uwlpd.training import DataSelection, RunDir, read_metrics, train

from .conftest import fast_params


def test_a_loader_over_jpeg_color_trains(dataset: Path, tmp_path: Path) -> None:
    lossy = tmp_path / "jpeg.zarr"
    convert_dataset(dataset, lossy, color_codec="jpeg:90")
    with uwlpd.open_dataset(lossy) as ds:
        assert str(ds.color_codec) == "jpeg:90"
    result = train(DataSelection(dataset=str(lossy), query='domain == "robot"'), tmp_path / "run",
                   fast_params(workers=1))
    assert result.step == 3
    losses = [r["loss"] for r in read_metrics(RunDir(tmp_path / "run"))]
    assert len(losses) == 3 and all(math.isfinite(v) and v > 0 for v in losses)
