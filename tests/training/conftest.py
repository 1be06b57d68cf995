"""Tiny generated datasets and fast training parameters for the training tests (2 threads at most)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(min(2, torch.get_num_threads()))

from uwlpd.training import TrainParams  # noqa: E402

from ..loaders.conftest import SIZE, make_dataset  # noqa: E402


def fast_params(**overrides: Any) -> TrainParams:
    """Parameters for a few quick steps at the generated frames' own size (64x48)."""
    fields: dict[str, Any] = dict(size=SIZE, crop_px=32, pretrain_steps=1, steps=2, batch_size=2, workers=0,
                                  log_every=1, checkpoint_every=1, keep_checkpoints=0, window=2, unroll=2,
                                  stride=2, threads=2)
    fields.update(overrides)
    return TrainParams(**fields)


@pytest.fixture(scope="package")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two robot trials (r0 target gold_mug, r1 bowl) and one sim trial, 6 frames of 48x64."""
    return make_dataset(tmp_path_factory.mktemp("training") / "ds.zarr")
