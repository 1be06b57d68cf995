"""FrameDataset and SequenceDataset: shapes, dtypes, channels, targets, crops, DataLoader workers."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from torch.utils.data import DataLoader  # noqa: E402

import uwlpd  # noqa: E402
from uwlpd.errors import LoaderError, ParamsError  # noqa: E402
from uwlpd.loaders import FrameDataset, LoaderParams, SequenceDataset  # noqa: E402

from .conftest import SIZE, make_dataset  # noqa: E402

CHANNELS = {"rgb": 3, "gray": 1, "flow": 3, "rgb+flow": 6, "gray+flow": 4}


@pytest.mark.parametrize("inputs", sorted(CHANNELS))
def test_frame_shapes_early(dataset: Path, inputs: str) -> None:
    ds = FrameDataset(dataset, ["r0", "r1"], inputs=inputs, size=SIZE)
    assert len(ds) == 12
    sample = ds[7]
    assert sample["input"].dtype == torch.float32
    assert tuple(sample["input"].shape) == (CHANNELS[inputs], 48, 64)
    assert sample["target"].dtype == torch.int64 and tuple(sample["target"].shape) == (48, 64)
    assert (sample["trial"], sample["frame"]) == ("r1", 1)
    if inputs in ("rgb", "gray"):
        assert sample["input"].min() >= 0 and sample["input"].max() <= 1


@pytest.mark.parametrize(("inputs", "channels"), [("rgb+flow", (3, 3)), ("gray+flow", (1, 3))])
def test_frame_shapes_late(dataset: Path, inputs: str, channels: tuple[int, int]) -> None:
    image, flow = FrameDataset(dataset, ["r0"], inputs=inputs, fusion="late", size=SIZE)[2]["input"]
    assert (image.shape[0], flow.shape[0]) == channels and image.shape[1:] == flow.shape[1:] == (48, 64)


def test_channels_match_the_frames(dataset: Path) -> None:
    with uwlpd.open_dataset(dataset) as opened:
        color = opened.trials["r0"].color[3]
        liquid = opened.trials["r0"].labels.liquid[3]
    sample = FrameDataset(dataset, ["r0"], inputs="rgb+flow", size=SIZE)[3]
    np.testing.assert_allclose(sample["input"][:3].permute(1, 2, 0).numpy() * 255, color, atol=1e-3)
    np.testing.assert_array_equal(sample["target"].numpy(), liquid)
    flow = sample["input"][3:]
    np.testing.assert_allclose(flow[0] ** 2 + flow[1] ** 2, 1.0, atol=1e-5)  # sin^2 + cos^2
    assert (flow[2] >= 0).all()


def test_resize_to_full_size(dataset: Path) -> None:
    sample = FrameDataset(dataset, ["r0"], inputs="gray")[5]
    assert tuple(sample["input"].shape) == (1, 300, 400)
    assert set(sample["target"].unique().tolist()) <= {0, 1} and sample["target"].sum() > 0


def test_targets_and_objects(dataset: Path) -> None:
    with uwlpd.open_dataset(dataset) as opened:
        liquid_all = opened.trials["s0"].labels.liquid_all[2]
    sim = FrameDataset(dataset, ["s0"], target="liquid_all", size=SIZE)[2]
    np.testing.assert_array_equal(sim["target"].numpy(), liquid_all)
    objects = FrameDataset(dataset, ["s0"], inputs="objects", size=(13, 10))[2]
    assert tuple(objects["input"].shape) == (3, 10, 13)
    assert set(objects["input"].unique().tolist()) <= {0.0, 1.0}
    with pytest.raises(LoaderError, match="liquid_all"):
        FrameDataset(dataset, ["r0"], target="liquid_all", size=SIZE)[0]


def test_selection_by_query(dataset: Path) -> None:
    ds = FrameDataset(dataset, query='domain == "robot" and target != "gold_mug"', size=SIZE)
    assert ds.trial_ids == ["r1"]
    with pytest.raises(LoaderError):
        FrameDataset(dataset, ["nope"])
    with pytest.raises(ParamsError, match="invalid loader parameters:\n  late fusion needs two inputs"):
        FrameDataset(dataset, inputs="rgb", fusion="late")


def test_sequences(dataset: Path) -> None:
    ds = SequenceDataset(dataset, ["r0", "r1"], window=4, stride=2, inputs="gray+flow", size=SIZE)
    assert ds.index == [("r0", 0), ("r0", 2), ("r1", 0), ("r1", 2)]
    sample = ds[1]
    assert tuple(sample["input"].shape) == (4, 4, 48, 64) and tuple(sample["target"].shape) == (4, 48, 64)
    frames = FrameDataset(dataset, ["r0"], inputs="gray+flow", size=SIZE)
    torch.testing.assert_close(sample["input"][1], frames[3]["input"])  # window 2..5, its frame 3
    with pytest.raises(LoaderError, match="at least 32"):
        SequenceDataset(dataset, ["r0"])  # 6 frames < the default window of 32


def test_crops_seeded_with_liquid(dataset: Path) -> None:
    params = LoaderParams(inputs="rgb", size=(400, 300), crop_px=160, seed=3)
    ds = FrameDataset(dataset, ["r0"], params=params)
    a, b = ds[4], ds[4]
    torch.testing.assert_close(a["input"], b["input"])
    assert tuple(a["input"].shape) == (3, 160, 160) and a["target"].sum() > 0
    first_epoch = [ds[i]["input"] for i in range(6)]
    ds.set_epoch(1)
    second_epoch = [ds[i]["input"] for i in range(6)]
    torch.testing.assert_close(ds[5]["input"], second_epoch[5])  # reproducible within an epoch
    assert any(not torch.equal(a, b) for a, b in zip(first_epoch, second_epoch, strict=True))
    seq = SequenceDataset(dataset, ["r1"], window=3, params=params)[1]
    assert tuple(seq["input"].shape) == (3, 3, 160, 160) and seq["target"].sum() > 0


def test_pickles_without_open_handles(dataset: Path) -> None:
    ds = FrameDataset(dataset, ["r0"], size=SIZE)
    ds[0]
    clone = pickle.loads(pickle.dumps(ds))
    assert clone._handle._ds is None
    torch.testing.assert_close(clone[0]["input"], ds[0]["input"])


@pytest.mark.parametrize("suffix", [".zarr", ".h5"])
def test_dataloader_with_two_workers(tmp_path: Path, suffix: str) -> None:
    path = make_dataset(tmp_path / f"ds{suffix}", robot=2, sim=0, frames=4)
    ds = FrameDataset(path, inputs="gray+flow", size=SIZE)
    direct = torch.stack([ds[i]["input"] for i in range(len(ds))])
    loader = DataLoader(ds, batch_size=3, num_workers=2, shuffle=False)
    batches = list(loader)
    assert [tuple(b["input"].shape) for b in batches] == [(3, 4, 48, 64)] * 2 + [(2, 4, 48, 64)]
    torch.testing.assert_close(torch.cat([b["input"] for b in batches]), direct)
    seq = SequenceDataset(path, window=2, inputs="gray+flow", fusion="late", size=SIZE)
    batch = next(iter(DataLoader(seq, batch_size=2, num_workers=2)))
    assert [tuple(t.shape) for t in batch["input"]] == [(2, 2, 1, 48, 64), (2, 2, 3, 48, 64)]
