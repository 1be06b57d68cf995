"""Transforms on field samples: resize and crop keep fields and intrinsics together."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uwlpd.errors import LoaderError  # noqa: E402
from uwlpd.loaders import Compose, CropAroundLiquid, FieldDataset, FrameDataset, PaperInputs, Resize  # noqa: E402
from uwlpd.loaders.inputs import resize_image, resize_labels, to_gray  # noqa: E402

from .conftest import SIZE  # noqa: E402


def _sample(frames: int | None = None) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    lead = () if frames is None else (frames,)
    liquid = np.zeros((*lead, 48, 64), np.uint8)
    liquid[..., 30:34, 50:54] = 1
    depth = rng.uniform(0.5, 1.5, (*lead, 48, 64)).astype(np.float32)
    depth[..., 0, 0] = np.nan
    return {"color": rng.integers(0, 256, (*lead, 48, 64, 3), dtype=np.uint8), "depth": depth,
            "liquid": liquid, "thermal_raw": np.full((*lead, 51, 64), 300.0, np.float32),
            "K": np.array([[100.0, 0, 31.5], [0, 90.0, 23.5], [0, 0, 1]], np.float32)}


def test_resize_scales_images_labels_and_the_camera_matrix() -> None:
    sample = _sample()
    out = Resize((32, 24))(sample, np.random.default_rng(0))
    np.testing.assert_array_equal(out["color"], resize_image(sample["color"], (32, 24)))
    np.testing.assert_array_equal(out["liquid"], resize_labels(sample["liquid"], (32, 24)))
    assert out["depth"].shape == (24, 32) and np.isnan(out["depth"][0, 0])  # nearest keeps holes as holes
    # Half the pixels: fx 100 -> 50; pixel centres kept: cx = (31.5 + 0.5) / 2 - 0.5 = 15.5.
    np.testing.assert_allclose(out["K"], [[50, 0, 15.5], [0, 45, 11.5], [0, 0, 1]])
    assert out["thermal_raw"].shape == (51, 64)  # the thermal camera's own pixels are left alone
    window = Resize((32, 24))(_sample(frames=3), np.random.default_rng(0))
    assert window["color"].shape == (3, 24, 32, 3) and window["liquid"].shape == (3, 24, 32)


def test_a_crop_holds_liquid_and_moves_the_principal_point() -> None:
    sample = _sample()
    for seed in range(5):
        out = CropAroundLiquid(16)(sample, np.random.default_rng(seed))
        assert out["color"].shape == (16, 16, 3) and out["liquid"].sum() > 0
        # The principal point moved by the crop's corner; every color-space field was cut there.
        top, left = 23.5 - float(out["K"][1, 2]), 31.5 - float(out["K"][0, 2])
        assert top == int(top) and left == int(left) and out["K"][0, 0] == 100
        rows, cols = slice(int(top), int(top) + 16), slice(int(left), int(left) + 16)
        for name in ("color", "depth", "liquid"):
            np.testing.assert_array_equal(out[name], sample[name][rows, cols])
    window = _sample(frames=2)
    window["liquid"][0] = 0  # liquid in one frame of the window is enough
    out = CropAroundLiquid(16)(window, np.random.default_rng(0))
    assert out["liquid"].shape == (2, 16, 16) and out["liquid"][1].sum() > 0


def test_flow_must_be_read_at_the_resize_size(dataset: Path) -> None:
    fields = FieldDataset(dataset, ["r0"], fields=["color", "flow", "liquid"], transform=Resize((32, 24)))
    with pytest.raises(LoaderError, match=r"flow was read at 64x48.*flow_size=\(32, 24\)"):
        fields[1]
    at_size = FieldDataset(dataset, ["r0"], fields=["color", "flow", "liquid"], flow_size=(32, 24),
                           transform=Compose([Resize((32, 24)), PaperInputs("gray+flow")]))
    paper = FrameDataset(dataset, ["r0"], inputs="gray+flow", size=(32, 24))
    torch.testing.assert_close(at_size[1]["input"], paper[1]["input"])
    torch.testing.assert_close(at_size[1]["label"], paper[1]["label"])


def test_paper_inputs_are_transforms_of_the_fields(dataset: Path) -> None:
    fields = FieldDataset(dataset, ["r0"], fields=["color", "liquid"], flow_size=SIZE)[2]
    paper = FrameDataset(dataset, ["r0"], inputs="gray", size=SIZE)[2]
    gray = to_gray(fields["color"]).astype(np.float32) / 255
    np.testing.assert_allclose(paper["input"][0].numpy(), gray, atol=1e-6)
    np.testing.assert_array_equal(paper["label"].numpy(), fields["liquid"])
    assert set(paper) == {"input", "label", "trial", "frame"}
