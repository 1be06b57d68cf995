"""``uwlpd export rerun``: the recording, read back through rerun's own RRD reader, holds the trial."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.demo import run_demo
from uwlpd.progress import ProgressEvent
from uwlpd.viz.trial import registered_thermal

from ..conftest import make_sim
from ..progress_checks import completed_task

rr = pytest.importorskip("rerun")

FRAMES = 12


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-trial demo dataset: synthetic robot recording, calibration, ingest (real intrinsics)."""
    out = tmp_path_factory.mktemp("rerun-demo")
    return Path(run_demo(str(out), trials=1, frames=FRAMES, scale=0.25, workers=1).dataset)


def read_rrd(path: Path) -> tuple[dict[str, dict[int, dict[str, Any]]], dict[str, dict[str, Any]]]:
    """Rows of an .rrd by rerun's reader: entity -> frame -> {column: value}, and entity -> static columns."""
    timed: dict[str, dict[int, dict[str, Any]]] = defaultdict(dict)
    static: dict[str, dict[str, Any]] = defaultdict(dict)
    for chunk in rr.chunk.RrdReader(path).stream():
        table = chunk.to_record_batch().to_pylist()
        for row in table:
            values = {k: v for k, v in row.items() if ":" in k and v is not None}
            if chunk.is_static:
                static[chunk.entity_path].update(values)
            else:
                timed[chunk.entity_path].setdefault(row["frame"], {}).update({**values, "time": row["time"]})
    return timed, static


def image(row: dict[str, Any], archetype: str, dtype: Any, channels: int = 1) -> np.ndarray:
    """An image of a read-back row: its buffer bytes shaped by its format."""
    fmt = row[f"{archetype}:format"][0]
    shape = (fmt["height"], fmt["width"]) + ((channels,) if channels > 1 else ())
    return np.frombuffer(bytes(row[f"{archetype}:buffer"][0]), dtype).reshape(shape)


def test_recording_holds_the_trial(demo: Path, tmp_path: Path) -> None:
    out = tmp_path / "trial.rrd"
    with uwlpd.open_dataset(demo) as ds:
        tid = ds.trial_ids[0]
        trial = ds.trials[tid]
        result = CliRunner().invoke(cli, ["export", "rerun", str(demo), tid, "-o", str(out)])
        assert result.exit_code == 0, result.output
        assert f"wrote {FRAMES} frames of {tid}" in result.stdout
        timed, static = read_rrd(out)
        expected = {"/camera/color", "/camera/depth", "/camera/liquid", "/camera/valid", "/camera/thermal",
                    "/thermal/raw", "/stats/liquid_px"}
        assert set(timed) == expected
        for entity in expected:
            assert sorted(timed[entity]) == list(range(FRAMES)), entity
        # the pinhole is the trial's color camera
        camera = trial.meta.color_camera
        assert camera is not None
        k = np.array(static["/camera"]["Pinhole:image_from_camera"][0]).reshape(3, 3).T  # column-major
        np.testing.assert_allclose(k, [[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1]], rtol=1e-6)
        assert static["/camera"]["Pinhole:resolution"][0] == [camera.width, camera.height]
        context = static["/camera/liquid"]["AnnotationContext:context"][0]
        labels = [c["class_description"]["info"]["label"] for c in context]
        assert labels == ["background", "liquid"]
        # the timeline is time_ns
        stamps_ns = trial.time_ns[:]
        got_ns = [int(timed["/camera/color"][i]["time"].value) for i in range(FRAMES)]
        assert got_ns == stamps_ns.tolist()
        # values against the stored arrays
        liquid = trial.labels.liquid[:]
        counts = liquid.reshape(FRAMES, -1).sum(axis=1)
        assert counts.max() > 100  # the demo trial pours
        for i in (0, FRAMES // 2, FRAMES - 1):
            row = timed["/camera/liquid"][i]
            np.testing.assert_array_equal(image(row, "SegmentationImage", np.uint8), liquid[i])
            assert timed["/stats/liquid_px"][i]["Scalars:scalars"] == [float(counts[i])]
            depth = timed["/camera/depth"][i]
            assert depth["DepthImage:meter"] == [1000.0]
            np.testing.assert_array_equal(image(depth, "DepthImage", np.uint16), trial.depth[i])
            np.testing.assert_array_equal(image(timed["/camera/color"][i], "Image", np.uint8, 3), trial.color[i])
            np.testing.assert_allclose(image(timed["/thermal/raw"][i], "Image", np.float32), trial.thermal_c(i))
            registered = registered_thermal(trial, i, ds.calibrations[trial.meta.calibration_id].map)[0]
            np.testing.assert_array_equal(image(timed["/camera/thermal"][i], "Image", np.float32), registered)
        assert 20 < float(trial.thermal_c(0).mean()) < 40  # degrees C, not centikelvin
    assert not list(tmp_path.glob(".trial.rrd.partial-*"))


def test_every_nth_frame_keeps_index_and_time(demo: Path, tmp_path: Path) -> None:
    from uwlpd.viz.rerun_export import export_rerun

    with uwlpd.open_dataset(demo) as ds:
        trial = ds.trials[ds.trial_ids[0]]
        events: list[ProgressEvent] = []
        result = export_rerun(ds, trial.id, tmp_path / "e.rrd", every=5, progress=events.append)
        stamps_ns = trial.time_ns[:]
    frames = completed_task(events, "export rerun", 3, "frame")
    assert [e.info["frame"] for e in frames[1:]] == [0, 5, 10]
    timed, _ = read_rrd(tmp_path / "e.rrd")
    assert result.frames == 3 and sorted(timed["/camera/depth"]) == [0, 5, 10]
    assert int(timed["/camera/depth"][10]["time"].value) == stamps_ns[10]


def test_sim_trial_without_intrinsics_or_thermal(tmp_path: Path, info: Any) -> None:
    path = tmp_path / "s.zarr"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_sim("s0", frames=3))
    from uwlpd.viz.rerun_export import export_rerun

    with uwlpd.open_dataset(path) as ds:
        result = export_rerun(ds, "s0", tmp_path / "s.rrd")
        objects = ds.trials["s0"].labels.objects[:]
    timed, static = read_rrd(tmp_path / "s.rrd")
    assert result.frames == 3 and "/camera" not in static
    assert set(timed) == {"/camera/color", "/camera/liquid", "/camera/objects", "/stats/liquid_px"}
    np.testing.assert_array_equal(image(timed["/camera/objects"][2], "SegmentationImage", np.uint8), objects[2])


def test_unknown_trial_is_a_clean_error(demo: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["export", "rerun", str(demo), "nope", "-o", str(tmp_path / "x.rrd")])
    assert result.exit_code == 1 and result.stderr.startswith("error: ") and "nope" in result.stderr
    assert "Traceback" not in result.output and not (tmp_path / "x.rrd").exists()


def test_missing_rerun_names_the_extra(demo: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    with uwlpd.open_dataset(demo) as ds:
        tid = ds.trial_ids[0]
    result = CliRunner().invoke(cli, ["export", "rerun", str(demo), tid, "-o", str(tmp_path / "x.rrd")])
    assert result.exit_code == 1 and "pip install 'uwlpd[rerun]'" in result.stderr
