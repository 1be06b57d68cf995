"""The demo job on built-in synthetic data: synth -> calibrate -> ingest -> query -> show."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from uwlpd.calib.calibrate import calibrate_path, save_calibration
from uwlpd.ingest.batch import IngestOptions, IngestReport, TrialOutcome, ingest
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.progress import Progress, ProgressEvent, ProgressTask
from uwlpd.store.dataset import open_dataset
from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording
from uwlpd.synth.robot import random_trial_params, write_robot_trial
from uwlpd.viz.calibration import write_pictures
from uwlpd.viz.trial import write_trial_frame

DEMO_QUERY = 'source == "mug" or fill >= 60'


@dataclass
class DemoResult:
    """Where the demo put things and what its query found."""

    out_dir: str
    dataset: str
    calibration: str
    report: IngestReport
    query: str
    matches: list[str]
    images: list[str] = field(default_factory=list)


def run_demo(
    out_dir: str, *, trials: int = 4, frames: int = 60, scale: float = 0.5, seed: int = 0, workers: int = 2,
    progress: Progress | None = None,
) -> DemoResult:
    """Generate recordings, calibrate, ingest them into a Zarr dataset, query it, draw a frame.

    Args:
        out_dir: directory for everything (an earlier demo there is replaced).
        trials, frames, scale: size of the synthetic recordings (scale 1 = 640x480).
        seed: seed of the recordings. workers: ingest processes.
        progress: gets a ``"demo"`` task in stages (recordings, calibration, then one per trial
            ingested), each event's ``item`` a short message of what was just done.
    """
    stages = ProgressTask(progress, "demo", trials + 2, "stage")
    root = Path(out_dir)
    for name in ("raw", "calibration", "dataset.zarr", "images"):
        shutil.rmtree(root / name, ignore_errors=True)
    (root / "images").mkdir(parents=True, exist_ok=True)
    recordings = []
    for i in range(trials):
        params = random_trial_params(i, seed, frames=frames, scale=scale)
        fill = [90, 60, 30, 0][i % 4]
        variables = params.variables.model_copy(update={"fill": fill, "trajectory": ["dump", "hold", "partial"][i % 3]})
        recordings.append(str(write_robot_trial(root / "raw", params.model_copy(update={"variables": variables}))))
    stages.advance(item=f"wrote {trials} synthetic recordings under {root / 'raw'}")
    board_params = BoardRecordingParams(scale=scale, poses=6, frames_per_pose=2)
    board = write_calibration_recording(root / "calibration", board_params)
    result = calibrate_path(str(board))
    calib = str(root / "calibration" / "calib.json")
    save_calibration(result, calib)
    overlay = str(root / "images" / "calibration-overlay.png")
    write_pictures(str(board), result, overlay)
    rmse = result.meta.rmse_thermal_px or 0.0
    stages.advance(item=f"calibrated: RMSE {rmse:.2f} thermal px over {len(result.meta.frames_used)} views")
    dataset = str(root / "dataset.zarr")
    info = DatasetInfo(name="uwlpd-demo", description="synthetic robot pouring trials")
    report = ingest(recordings, calib, dataset, IngestOptions(workers=workers, info=info),
                    progress=lambda event: _ingested(stages, event))
    with open_dataset(dataset) as ds:
        matches = ds.query(DEMO_QUERY)
        images = [overlay]
        for tid in matches[:2]:
            trial = ds.trials[tid]
            images.append(write_trial_frame(ds, trial, len(trial) * 3 // 4, root / "images" / f"{tid}.png"))
    return DemoResult(os.fspath(root), dataset, calib, report, DEMO_QUERY, matches, images)


def _ingested(stages: ProgressTask, event: ProgressEvent) -> None:
    """One demo stage per trial the ingest reports (not its first event, which reports none)."""
    outcome = event.info.get("outcome")
    if isinstance(outcome, TrialOutcome):
        stages.advance(item=_outcome(outcome))


def _outcome(outcome: TrialOutcome) -> str:
    return f"ingested {outcome.trial_id}: {outcome.status} ({outcome.frames} frames, {outcome.seconds:.1f} s)"
