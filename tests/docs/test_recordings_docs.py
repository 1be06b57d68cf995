"""docs/recordings.md and docs/synth.md: the reading snippets on synthetic recordings, the
folder layout and ``timestamps.csv`` of a folder capture, the error messages shown, and the
``uwlpd synth`` synopses against the commands."""

from __future__ import annotations

import csv
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.docs.markdown import exec_snippet, find, runs
from tests.docs.shell import check_synopsis, synopsis_lines, uwlpd
from tests.recordings import (
    T0_NS,
    compressed,
    default_streams,
    ros1_records,
    write_raw_mcap,
)
from tests.recordings.test_unreadable import FOREIGN
from uwlpd.errors import MissingStreamError, UnsupportedEncodingError

RECORDINGS = "docs/recordings.md"
READING = "from uwlpd.recordings import open_recording\nfrom uwlpd.recordings.sync"


@runs((RECORDINGS, "recording ──open_recording──▶"), (RECORDINGS, READING))
def test_the_reading_snippet_opens_and_synchronises_a_trial_directory(room: Callable[..., Path]) -> None:
    where = room("recordings")
    shutil.copytree(where / "uwlpd-demo" / "raw" / "synth-0000-0000", where / "captures" / "trial-007")
    names: dict[str, object] = {}
    values = exec_snippet(find(RECORDINGS, READING).text, RECORDINGS, names)
    color, depth, thermal, stamps, printed = values
    assert printed is None  # print(sync.quality)
    assert color.dtype == np.uint8 and color.ndim == 4 and color.shape[-1] == 3  # type: ignore[attr-defined]
    assert depth.dtype == np.uint16 and depth.shape[1:] == color.shape[1:3]  # type: ignore[attr-defined]
    assert thermal.dtype == np.uint16 and thermal.ndim == 3  # type: ignore[attr-defined]
    assert stamps.dtype == np.int64 and np.all(np.diff(stamps) > 0)  # type: ignore[attr-defined, call-overload]
    sync, rec = names["sync"], names["rec"]
    assert names["color"].shape[0] == len(sync.time_ns)  # type: ignore[attr-defined]
    # the diagram's names: what open_recording and synchronise give
    diagram = find(RECORDINGS, "recording ──open_recording──▶").text
    for field in re.search(r"Recording \(([^)]*)\)", diagram)[1].split(", "):  # type: ignore[index]
        assert hasattr(rec, field), field
    assert "time_ns" in diagram and hasattr(sync, "time_ns") and hasattr(sync, "quality")
    assert all(len(getattr(sync, role)) == len(sync.time_ns) for role in ("color", "depth", "thermal"))  # type: ignore[attr-defined]


@runs((RECORDINGS, "capture/"), (RECORDINGS, "stream,index,stamp_ns,path"))
def test_a_folder_capture_has_the_layout_and_timestamps_shown(room: Callable[..., Path]) -> None:
    where = room("folder-capture")
    uwlpd(["synth", "robot", "caps", "--trials", "1", "--format", "folder", "--frames", "3", "--scale", "0.25",
           "--workers", "1"])
    capture = where / "caps" / "synth-0000-0000"
    for line in find(RECORDINGS, "capture/").text.splitlines()[1:]:
        name = line.split()[0]
        assert (capture / name).is_file(), name
    shown = find(RECORDINGS, "stream,index,stamp_ns,path").text.splitlines()
    real = (capture / "timestamps.csv").read_text().splitlines()
    assert real[0] == shown[0]
    row = re.compile(r"^(color|depth|thermal),\d+,\d{19},\1/\d{6}\.(png|tiff)$")
    assert all(row.match(line) for line in shown[1:]) and all(row.match(line) for line in real[1:]), real[:4]
    firsts = {r["stream"]: r["path"] for r in reversed(list(csv.DictReader(real)))}
    assert firsts == {line.split(",")[0]: line.split(",")[3] for line in shown[1:]}


def _message(error: Exception, path: Path) -> str:
    return str(error).replace(str(path), "run.mcap")


@runs((RECORDINGS, "run.mcap: no image topic uwlpd can read:"))
def test_the_unreadable_topics_message_is_the_reader_s(tmp_path: Path) -> None:
    from uwlpd.recordings import open_recording

    h264 = ros1_records([compressed("/cam/h264", T0_NS, "h264", b"\x00\x00\x00\x01\x67\x42\x00\x0a")])
    path = write_raw_mcap(tmp_path / "run.mcap", [FOREIGN["json"], *h264])
    with pytest.raises(UnsupportedEncodingError) as info:
        open_recording(path)
    assert _message(info.value, path) == find(RECORDINGS, "run.mcap: no image topic uwlpd can read:").text.rstrip()


@runs((RECORDINGS, "run.mcap: no depth stream;"))
def test_the_missing_stream_message_is_the_reader_s(tmp_path: Path) -> None:
    from uwlpd.recordings import open_recording

    path = write_raw_mcap(tmp_path / "run.mcap", [*ros1_records(default_streams(("color", "thermal"))),
                                                  FOREIGN["json"]])
    with pytest.raises(MissingStreamError) as info:
        open_recording(path).depth  # noqa: B018
    assert _message(info.value, path) == find(RECORDINGS, "run.mcap: no depth stream;").text.rstrip()


@runs((RECORDINGS, "from uwlpd.recordings import open_recording\n\nrec"))
def test_topic_overrides_read_the_named_topics(room: Callable[..., Path]) -> None:
    from uwlpd.synth import random_trial_params, write_robot_trial
    from uwlpd.synth.writers.base import Topics

    where = room("overrides")
    topics = Topics(color="/right/image", depth="/camera/aligned_depth_to_color/image_raw", thermal="/lwir/image_raw")
    params = random_trial_params(0, 0, frames=3, scale=0.25).model_copy(update={"trial_id": "run", "topics": topics})
    write_robot_trial(where, params)
    (where / "run" / "trial.yaml").unlink()
    shutil.move(where / "run" / "run.mcap", where / "run.mcap")
    names: dict[str, object] = {}
    exec_snippet(find(RECORDINGS, "from uwlpd.recordings import open_recording\n\nrec").text, RECORDINGS, names)
    rec = names["rec"]
    assert [rec.stream(r).topic for r in ("color", "depth", "thermal")] == [  # type: ignore[attr-defined]
        topics.color, topics.depth, topics.thermal]


SYNTH = "docs/synth.md"
SYNOPSIS = "uwlpd synth robot OUT"

QUICK_SYNTH = {
    "robot": ["--trials", "1", "--frames", "3", "--scale", "0.25", "--workers", "1"],
    "calibration": ["--scale", "0.25", "--poses", "2"],
    "sim": ["--renders", "1", "--frames", "3", "--size", "80x60"],
    "preview": ["--frames", "30"],
}
"""Small sizes appended to each synopsis's required words (click takes the last value)."""


@runs((SYNTH, SYNOPSIS), (SYNTH, "OUT/<trial_id>/"))
def test_the_synth_synopses_name_real_options_and_make_what_is_described(room: Callable[..., Path]) -> None:
    where = room("synth")
    for line in synopsis_lines(find(SYNTH, SYNOPSIS).text):
        required = check_synopsis(line)
        kind = required[2]
        out = "preview.png" if kind == "preview" else kind
        assert required[3] == ("OUT.png" if kind == "preview" else "OUT"), required
        uwlpd([*required[:3], out, *required[4:], *QUICK_SYNTH[kind]])
    assert (where / "preview.png").stat().st_size > 0
    assert (where / "calibration" / "synth-calib").is_dir() and any((where / "sim").iterdir())
    layout = find(SYNTH, "OUT/<trial_id>/").text
    for fmt, names in (("mcap", ["synth-0000-0000.mcap"]), ("mcap-ros1", ["synth-0000-0000.mcap"]),
                       ("ros1", ["synth-0000-0000.bag"]),
                       ("folder", ["color", "depth", "thermal", "timestamps.csv"])):
        assert f"({fmt}" in layout or f", {fmt}" in layout or f"({fmt})" in layout, fmt
        out = where / "robot" if fmt == "mcap" else where / f"robot-{fmt}"
        if fmt != "mcap":
            uwlpd(["synth", "robot", str(out), "--format", fmt, *QUICK_SYNTH["robot"]])
        trial = out / "synth-0000-0000"
        assert sorted(p.name for p in trial.iterdir()) == sorted([*names, "trial.yaml", "truth.npz"]), fmt


@runs((SYNTH, "from pathlib import Path"))
def test_the_synth_snippet_writes_a_trial_and_its_truth(room: Callable[..., Path]) -> None:
    where = room("synth-python")
    names: dict[str, object] = {}
    exec_snippet(find(SYNTH, "from pathlib import Path").text, SYNTH, names)
    truth = names["truth"]
    assert (where / "out" / "synth-0007-0000").is_dir() or Path(str(names["trial_dir"])).is_dir()
    assert truth.liquid.dtype == np.uint8 and truth.liquid.shape[1:] == (240, 320)  # type: ignore[attr-defined]
    assert 50 <= truth.liquid.shape[0] <= 60  # type: ignore[attr-defined]
