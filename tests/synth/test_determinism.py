"""Same seed, same bytes; another seed, other frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uwlpd.synth import load_truth, write_robot_trial

from .conftest import tiny_params


def test_same_seed_same_recording(tmp_path: Path, tiny_recordings: dict[str, Path]) -> None:
    again = write_robot_trial(tmp_path, tiny_params(), "mcap")
    assert (again / "tiny.mcap").read_bytes() == (tiny_recordings["mcap"] / "tiny.mcap").read_bytes()
    assert (again / "trial.yaml").read_text() == (tiny_recordings["mcap"] / "trial.yaml").read_text()
    a, b = load_truth(again), load_truth(tiny_recordings["mcap"])
    assert a.liquid is not None and b.liquid is not None
    assert np.array_equal(a.liquid, b.liquid) and np.array_equal(a.color_stamp_ns, b.color_stamp_ns)


def test_worker_processes_give_the_same_recording(tmp_path: Path, tiny_recordings: dict[str, Path]) -> None:
    pooled = write_robot_trial(tmp_path, tiny_params(), "mcap", workers=2)
    assert (pooled / "tiny.mcap").read_bytes() == (tiny_recordings["mcap"] / "tiny.mcap").read_bytes()


def test_other_seed_other_recording(tmp_path: Path, tiny_recordings: dict[str, Path]) -> None:
    other = write_robot_trial(tmp_path, tiny_params(seed=4), "mcap")
    assert (other / "tiny.mcap").read_bytes() != (tiny_recordings["mcap"] / "tiny.mcap").read_bytes()


def test_truth_file_round_trip(tiny_recordings: dict[str, Path]) -> None:
    truth = load_truth(tiny_recordings["folder"] / "truth.npz")
    assert truth.kind == "robot"
    assert truth.liquid is not None and truth.liquid.dtype == np.uint8
    assert truth.liquid.shape == (len(truth.color_stamp_ns), 120, 160)
    assert truth.affine_thermal_to_color.shape == (2, 3)
    assert truth.table_plane is not None
    n, d = truth.table_plane[:3], truth.table_plane[3]
    # the world origin (target base, on the table) lies on the plane, at the affine's depth
    origin_c = np.linalg.inv(truth.color_pose) @ np.array([0.0, 0.0, 0.0, 1.0])
    assert abs(n @ origin_c[:3] + d) < 1e-9
    assert abs(origin_c[2] - truth.affine_depth_m) < 1e-9
    assert truth.onset == truth.onset_frame == 0
