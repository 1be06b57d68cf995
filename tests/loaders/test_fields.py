"""FieldDataset / FieldSequenceDataset: the stored arrays, converted by hand, in every sample; workers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from torch.utils.data import DataLoader  # noqa: E402

import uwlpd  # noqa: E402
from uwlpd.calib.register import BoxRegistration  # noqa: E402
from uwlpd.demo import run_demo  # noqa: E402
from uwlpd.errors import LoaderError  # noqa: E402
from uwlpd.loaders import FIELDS, FieldDataset, FieldSequenceDataset  # noqa: E402
from uwlpd.viz.trial import registered_thermal  # noqa: E402

ACCEPTANCE = ["color", "depth", "thermal", "liquid", "valid", "time"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One synthetic robot trial ingested with its calibration (parallax) and color intrinsics."""
    out = tmp_path_factory.mktemp("fields-demo")
    return Path(run_demo(str(out), trials=1, frames=6, scale=0.25, workers=1).dataset)


def _by_hand(ds: uwlpd.Dataset, trial_id: str, i: int) -> dict[str, np.ndarray]:
    """Frame ``i`` of the stored arrays in the documented units, computed here from the raw values."""
    trial = ds.trial(trial_id)
    depth_mm = trial.depth[i]
    attrs = trial.thermal.attrs
    assert attrs["units"] == "degC"  # CF packed data: deg C = counts * scale_factor + add_offset
    kelvin = trial.thermal[i].astype(np.float64) * attrs["scale_factor"] + attrs["add_offset"] + 273.15
    thermal_map = ds.calibrations[trial.meta.calibration_id].map
    assert thermal_map.parallax is not None  # so registration is at each pixel's depth
    h, w = depth_mm.shape
    registered = BoxRegistration(kelvin.astype(np.float32), depth_mm, thermal_map, (0, 0, w, h)).values
    cam = trial.meta.color_camera
    assert cam is not None
    return {
        "color": trial.color[i], "depth": np.where(depth_mm == 0, np.nan, depth_mm / 1000.0),
        "thermal": registered, "thermal_raw": kelvin, "liquid": trial.labels.liquid[i],
        "valid": trial.labels.valid[i], "time": trial.time_ns[i],
        "time_s": (trial.time_ns[i] - trial.time_ns[0]) / 1e9,
        "K": np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]]),
    }


def test_a_sample_is_the_stored_arrays_in_units(demo: Path) -> None:
    data = FieldDataset(demo, fields=[*ACCEPTANCE, "thermal_raw", "time_s", "K"])
    with uwlpd.open_dataset(demo) as ds:
        trial_id = ds.trial_ids[0]
        assert len(data) == len(ds.trial(trial_id))
        for i in (0, len(data) - 1):
            sample, want = data[i], _by_hand(ds, trial_id, i)
            assert (sample["trial"], sample["frame"]) == (trial_id, i)
            assert sample["color"].dtype == np.uint8 and sample["color"].shape[2] == 3
            np.testing.assert_array_equal(sample["color"], want["color"])
            assert sample["depth"].dtype == np.float32
            np.testing.assert_array_equal(np.isnan(sample["depth"]), np.isnan(want["depth"]))
            np.testing.assert_allclose(sample["depth"], want["depth"], rtol=1e-6, equal_nan=True)
            for name in ("thermal", "thermal_raw"):
                assert sample[name].dtype == np.float32
                np.testing.assert_allclose(sample[name], want[name], atol=2e-3)  # float32 at ~300 K
            assert 250 < float(np.median(sample["thermal"])) < 400  # kelvin, not deg C or counts
            np.testing.assert_array_equal(sample["liquid"], want["liquid"])
            np.testing.assert_array_equal(sample["valid"], want["valid"])
            assert sample["time"].dtype == np.int64 and sample["time"] == want["time"]
            assert sample["time_s"] == pytest.approx(want["time_s"], abs=1e-9)
            assert sample["K"].dtype == np.float32
            np.testing.assert_allclose(sample["K"], want["K"], rtol=1e-6)
            # the pictures register the same way (deg C there)
            trial = ds.trial(trial_id)
            thermal_c = registered_thermal(trial, i, ds.calibrations[trial.meta.calibration_id].map)[0]
            np.testing.assert_allclose(sample["thermal"] - 273.15, thermal_c, atol=2e-3)


def test_two_workers_give_batches_of_the_documented_shapes(demo: Path) -> None:
    frames = FieldDataset(demo, fields=[*ACCEPTANCE, "K"])
    h, w = frames[0]["color"].shape[:2]
    batch = next(iter(DataLoader(frames, batch_size=3, num_workers=2)))
    shapes = {k: (tuple(v.shape), v.dtype) for k, v in batch.items() if isinstance(v, torch.Tensor)}
    assert shapes == {
        "color": ((3, h, w, 3), torch.uint8), "depth": ((3, h, w), torch.float32),
        "thermal": ((3, h, w), torch.float32), "liquid": ((3, h, w), torch.uint8),
        "valid": ((3, h, w), torch.uint8), "time": ((3,), torch.int64), "K": ((3, 3, 3), torch.float32),
        "frame": ((3,), torch.int64),
    }
    assert batch["frame"].tolist() == [0, 1, 2] and len(batch["trial"]) == 3
    direct = torch.from_numpy(np.stack([frames[i]["thermal"] for i in range(3)]))
    torch.testing.assert_close(batch["thermal"], direct, equal_nan=True)
    windows = FieldSequenceDataset(demo, fields=ACCEPTANCE, window=2, stride=1)
    batch = next(iter(DataLoader(windows, batch_size=2, num_workers=2)))
    assert tuple(batch["depth"].shape) == (2, 2, h, w) and tuple(batch["time"].shape) == (2, 2)
    assert (batch["time"][:, 1] > batch["time"][:, 0]).all()


def test_fields_a_trial_lacks_are_refused_naming_it(demo: Path, tmp_path: Path) -> None:
    from ..conftest import make_sim

    with pytest.raises(LoaderError, match=r"unknown field.*'temperature'"):
        FieldDataset(demo, fields=["color", "temperature"])
    path = tmp_path / "sim.zarr"
    meta, arrays = make_sim("s0")
    with uwlpd.create_dataset(path, {"name": "sim"}) as writer:
        writer.add_trial(meta, arrays)
    with pytest.raises(LoaderError, match=r"trial 's0'.*'thermal' needs array 'thermal'") as caught:
        FieldDataset(path, fields=["color", "thermal", "valid", "K"])
    assert "labels/valid" in str(caught.value) and "color_camera" in str(caught.value)
    assert set(FIELDS) >= {*ACCEPTANCE, "thermal_raw", "thermal_counts", "flow", "K", "time_s"}


def test_registered_thermal_needs_the_calibration(tmp_path: Path) -> None:
    from ..conftest import make_robot

    path = tmp_path / "robot.zarr"
    meta, arrays = make_robot("r0")
    with uwlpd.create_dataset(path, {"name": "robot"}) as writer:
        writer.add_trial(meta, arrays)
    with pytest.raises(LoaderError, match=r"needs the trial's calibration.*'thermal_raw'"):
        FieldDataset(path, fields=["thermal"])
    raw = FieldDataset(path, fields=["thermal_raw", "thermal_counts"])[1]
    np.testing.assert_allclose(raw["thermal_raw"], arrays["thermal"][1] * 0.01, atol=1e-3)  # centikelvin
    np.testing.assert_array_equal(raw["thermal_counts"], arrays["thermal"][1])


def test_the_loaders_doc_snippets_run(demo: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from ..docs.markdown import blocks

    monkeypatch.chdir(tmp_path)
    (tmp_path / "ds.zarr").symlink_to(demo)
    first, second = (block.text for block in blocks("docs/loaders.md") if block.lang == "python")
    names: dict[str, object] = {}
    exec(compile(first, "docs/loaders.md", "exec"), names)
    batch = names["batch"]
    assert isinstance(batch, dict) and batch["thermal"].dtype == torch.float32 and batch["thermal"].ndim == 3
    exec(compile(second, "docs/loaders.md", "exec"), names)
    sample = names["ds"][0]  # type: ignore[index]
    assert tuple(sample["input"].shape) == (4, 160, 160) and sample["label"].dtype == torch.int64
