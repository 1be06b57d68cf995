"""docs/pipeline.md's synopses: every option they show exists with the choices and defaults
shown, and their required words run on the demo's recordings (one of them for ``RECORDINGS...``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from tests.docs.markdown import find, runs
from tests.docs.shell import check_synopsis, fill, synopsis_lines, uwlpd

VALUES = {
    "BOARD_RECORDING_OR_FOLDER": "uwlpd-demo/calibration/synth-calib",
    "SOURCE": "uwlpd-demo/calibration/synth-calib",
    "RECORDINGS...": "uwlpd-demo/raw/synth-0000-0000",
    "DATASET": "ds.zarr",
    "TRIAL": "synth-0000-0000",
}


@runs(("docs/pipeline.md", "uwlpd calibrate BOARD_RECORDING_OR_FOLDER -o calib.json"))
def test_calibrate_ingest_and_show_as_shown(room: Callable[..., Path]) -> None:
    where = room("pipeline")
    lines = synopsis_lines(find("docs/pipeline.md", "uwlpd calibrate BOARD_RECORDING_OR_FOLDER").text)
    assert [line.split()[1] for line in lines] == ["calibrate", "ingest", "show"]
    for line in lines:
        uwlpd(fill(check_synopsis(line), VALUES))
    assert json.loads((where / "calib.json").read_text())["rmse_px"] > 0
    assert json.loads(uwlpd(["info", "ds.zarr", "--json"]).stdout)["trial_ids"] == ["synth-0000-0000"]
    assert (where / "overlay.png").stat().st_size > 0


@runs(("docs/pipeline.md", "uwlpd calibrate SOURCE [-o calib.json]"))
def test_the_calibrate_synopsis_names_its_options_and_defaults(room: Callable[..., Path]) -> None:
    where = room("calibrate")
    (line,) = synopsis_lines(find("docs/pipeline.md", "uwlpd calibrate SOURCE [-o calib.json]").text)
    uwlpd(fill(check_synopsis(line), VALUES))
    assert (where / "calib.json").is_file()  # the default -o
