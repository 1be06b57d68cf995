"""``uwlpd ingest-sim``: render folders from ``uwlpd synth sim`` become sim trials with the right labels."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import zarr
from click.testing import CliRunner

import uwlpd
from uwlpd.calib.calibrate import load_calibration
from uwlpd.cli.main import cli
from uwlpd.errors import IngestError, SimIngestError
from uwlpd.ingest.batch import ingest, ingest_sources
from uwlpd.ingest.sim import RenderSource, SimIngestParams, decode_ground_truth, ingest_sim, scan_render_folder
from uwlpd.ingest.sources import IngestReport, TrialOutcome
from uwlpd.ingest.trial import RecordingSource
from uwlpd.progress import ProgressEvent
from uwlpd.store.validate import validate_dataset
from uwlpd.synth import parse_render_folder_name


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture(scope="module")
def renders(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = tmp_path_factory.mktemp("renders")
    code, stdout, _ = run("synth", "sim", str(out), "--renders", "2", "--frames", "24", "--size", "64x48",
                          "--seed", "3")
    assert code == 0
    return [Path(line) for line in stdout.split()]


def test_ground_truth_rule_by_hand() -> None:
    # R, G, B, alpha -> objects, visible liquid, all liquid
    cases = [
        ((0, 0, 0, 0), 0, 0, 0),            # nothing
        ((255, 0, 0, 0), 1, 0, 0),          # source
        ((255, 255, 0, 127), 2, 0, 0),      # target in front of the source
        ((0, 255, 255, 127), 2, 0, 1),      # liquid hidden behind the target
        ((255, 255, 255, 255), 3, 1, 1),    # liquid on top of both
        ((255, 0, 255, 0), 1, 0, 1),        # liquid behind the source
        ((0, 200, 0, 120), 2, 0, 0),        # anti-aliased target edge
        ((0, 0, 60, 255), 0, 0, 0),         # liquid covering too little of the pixel
    ]
    rgba = np.array([[c for c, *_ in cases]], np.uint8)
    labels = decode_ground_truth(rgba)
    assert labels["labels/objects"][0].tolist() == [o for _, o, _, _ in cases]
    assert labels["labels/liquid"][0].tolist() == [v for _, _, v, _ in cases]
    assert labels["labels/liquid_all"][0].tolist() == [a for *_, a in cases]


def _expected(folder: Path, frame: int) -> dict[str, np.ndarray]:
    """The generator's own truth read back from its PNG, with its exact values (0/127/255)."""
    bgra = cv2.imread(str(folder / f"ground_truth{frame:04d}.png"), cv2.IMREAD_UNCHANGED)
    r, g, b, a = (bgra[..., i] for i in (2, 1, 0, 3))
    objects = np.select([(a == 255) & (b == 255), (a == 127) & (g == 255), (a == 0) & (r == 255)], [3, 2, 1], 0)
    return {"labels/objects": objects, "labels/liquid": (objects == 3), "labels/liquid_all": b == 255}


def test_ingest_sim_decodes_the_generators_truth(renders: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "sim.zarr"
    code, stdout, _ = run("ingest-sim", *map(str, renders), "-o", str(out))
    assert code == 0 and "2 written" in stdout
    ds = uwlpd.open_dataset(out)
    assert ds.trial_ids == sorted(r.name for r in renders)
    liquid_seen = 0
    for folder in renders:
        trial = ds.trial(folder.name)
        assert trial.domain == "sim" and trial.meta.variables == parse_render_folder_name(folder.name)
        np.testing.assert_array_equal(trial.time_ns[:], np.rint(np.arange(24) * 1e9 / 30).astype(np.int64))
        for frame in (0, 12, 23):
            rgb = cv2.imread(str(folder / f"data{frame:04d}.png"))[..., ::-1]
            np.testing.assert_array_equal(trial.color[frame], rgb)
            for name, expected in _expected(folder, frame).items():
                np.testing.assert_array_equal(trial[name][frame], expected.astype(np.uint8), err_msg=name)
        visible, everything = trial["labels/liquid"][:], trial["labels/liquid_all"][:]
        assert np.all(visible <= everything)
        liquid_seen += int(visible.sum())
        with open(folder / "lip_loc.csv") as f:
            lip = [[float(row[c]) for c in ("x_px", "y_px", "x_m", "y_m", "z_m")] for row in csv.DictReader(f)]
        np.testing.assert_allclose(trial["cache/lip_loc"][:], np.array(lip, np.float32))
    assert liquid_seen > 0


def test_existing_trials_need_a_choice_and_hdf5_works(renders: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "sim.h5"
    assert run("ingest-sim", str(renders[0]), "-o", str(out))[0] == 0
    code, _, stderr = run("ingest-sim", *map(str, renders), "-o", str(out))
    assert code == 1 and stderr.startswith("error: ") and "--resume" in stderr
    code, stdout, _ = run("ingest-sim", *map(str, renders), "-o", str(out), "--skip-existing")
    assert code == 0 and "1 written, 1 skipped" in stdout
    assert uwlpd.open_dataset(out).trial_ids == sorted(r.name for r in renders)


def test_bad_folders_are_user_errors(renders: list[Path], tmp_path: Path) -> None:
    bad_name = tmp_path / "not_a_render"
    shutil.copytree(renders[0], bad_name)
    missing = tmp_path / renders[0].name
    shutil.copytree(renders[0], missing)
    (missing / "ground_truth0005.png").unlink()
    for folder, message in ((bad_name, "is not a render folder name"), (missing, "frames 5 lack")):
        code, _, stderr = run("ingest-sim", str(folder), "-o", str(tmp_path / "x.zarr"))
        assert code == 1 and stderr.startswith("error: ") and message in stderr, stderr
        assert "Traceback" not in stderr
    assert not (tmp_path / "x.zarr").exists()


def test_resume_skips_what_is_there_and_redoes_partials(renders: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "sim.zarr"
    ingest_sim(renders[:1], out)
    with pytest.raises(IngestError, match=r"already in.*--resume") as caught:
        ingest_sim(renders, out)
    report = caught.value.report  # type: ignore[attr-defined]
    assert [(o.trial_id, o.status) for o in report.outcomes] == [(renders[0].name, "failed")]  # nothing ran
    assert uwlpd.open_dataset(out).trial_ids == [renders[0].name]
    zarr.open_group(out / "trials" / ".partial-left-over-abc", mode="w", attributes={"complete": False})
    seen: list[ProgressEvent] = []
    report = ingest_sim(renders, out, SimIngestParams(resume=True), progress=seen.append)
    assert [(o.trial_id, o.status) for o in report.outcomes] == [(r.name, s) for r, s in
                                                                  zip(renders, ("skipped", "written"), strict=True)]
    assert [e.info.get("outcome") for e in seen] == [None, *report.outcomes]  # the first event reports none
    assert [e.done for e in seen] == [0, 1, 2] and {e.total for e in seen} == {2}
    assert not (out / "trials" / ".partial-left-over-abc").exists()
    assert uwlpd.open_dataset(out).trial_ids == sorted(r.name for r in renders)
    code, stdout, _ = run("ingest-sim", *map(str, renders), "-o", str(out), "--resume")
    assert code == 0 and "0 written, 2 skipped" in stdout
    assert validate_dataset(str(out)).ok


def test_one_report_type_and_one_error_root_for_both_ingests(
    renders: list[Path], recordings: list[Path], calibration: Path, tmp_path: Path
) -> None:
    assert issubclass(SimIngestError, IngestError)
    out = tmp_path / "mixed.zarr"
    robot = ingest([str(recordings[0])], str(calibration), str(out))
    sim = ingest_sim(renders[:1], out)
    assert type(robot) is type(sim) is IngestReport
    assert {type(o) for o in robot.outcomes + sim.outcomes} == {TrialOutcome}
    assert sim.outcomes[0].frames == 24 and robot.outcomes[0].frames > 0
    cal = load_calibration(str(calibration))
    sources = [RecordingSource(str(recordings[1]), cal.meta), RenderSource(scan_render_folder(renders[1]))]
    mixed = ingest_sources(sources, str(tmp_path / "both.h5"), calibrations=[cal])
    assert [o.status for o in mixed.outcomes] == ["written", "written"]
    with uwlpd.open_dataset(tmp_path / "both.h5") as ds:
        assert sorted(ds.trial(t).domain for t in ds.trial_ids) == ["robot", "sim"]
    assert validate_dataset(str(tmp_path / "both.h5")).ok


def test_ingest_sim_with_a_color_codec_keeps_the_labels(renders: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "sim.zarr"
    code, stdout, _ = run("ingest-sim", *map(str, renders), "-o", str(out), "--color-codec", "jpegxl:lossless")
    assert code == 0 and "2 written" in stdout
    with uwlpd.open_dataset(out) as ds:
        assert str(ds.color_codec) == "jpegxl:lossless"
        trial = ds.trial(renders[0].name)
        np.testing.assert_array_equal(trial.color[5], cv2.imread(str(renders[0] / "data0005.png"))[..., ::-1])
        for name, expected in _expected(renders[0], 5).items():
            np.testing.assert_array_equal(trial[name][5], expected.astype(np.uint8), err_msg=name)
        assert trial.meta.provenance is not None and trial.meta.provenance.color_codec == "jpegxl:lossless"
    code, _, stderr = run("ingest-sim", str(renders[0]), "-o", str(tmp_path / "x.zarr"), "--color-codec", "gif")
    assert code == 1 and "unknown kind 'gif'" in stderr and not (tmp_path / "x.zarr").exists()
