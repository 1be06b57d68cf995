"""Recordings holding only some of the three streams open with the streams they have."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.recordings import (
    COLOR_TOPIC,
    PERIOD_NS,
    T0_NS,
    THERMAL_TOPIC,
    color_frames,
    default_streams,
    stamps,
    thermal_frames,
    write_bag,
    write_mcap,
)
from uwlpd.errors import MissingStreamError, RecordingError
from uwlpd.recordings import Recording, open_recording
from uwlpd.recordings.sync import synchronise

_WRITERS = {"mcap": write_mcap, "ros1": write_bag}


@pytest.mark.parametrize("fmt", sorted(_WRITERS))
def test_only_color(tmp_path: Path, fmt: str) -> None:
    path = _WRITERS[fmt](tmp_path / f"c.{'bag' if fmt == 'ros1' else 'mcap'}", default_streams(("color",)))
    rec = open_recording(path)
    assert set(rec.streams) == {"color"}
    np.testing.assert_array_equal(rec.color.frames, color_frames(2))
    with pytest.raises(MissingStreamError, match=re.escape(
        f"{path}: no depth stream; streams present: color from {COLOR_TOPIC} (rgb8); image topics not used: none"
    )):
        rec.depth  # noqa: B018


def test_only_thermal(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "t.mcap", default_streams(("thermal",)))
    rec = open_recording(path)
    assert set(rec.streams) == {"thermal"} and rec.cameras == {}
    np.testing.assert_array_equal(rec.thermal.frames, thermal_frames(2))
    (thermal,) = rec.require("thermal")
    assert thermal is rec.thermal
    with pytest.raises(MissingStreamError) as info:
        rec.require("color", "depth", "thermal")
    assert str(info.value).startswith(
        f"{path}: no color or depth stream; streams present: thermal from {THERMAL_TOPIC} (mono16);"
    )
    assert str(info.value).endswith("name the topic to read with --color-topic or --depth-topic")
    assert info.value.roles == ("color", "depth")
    with pytest.raises(MissingStreamError, match="no color stream"):
        synchronise(rec)


def test_require_gives_the_streams_in_the_order_asked(tmp_path: Path) -> None:
    rec = open_recording(write_mcap(tmp_path / "x.mcap", default_streams()))
    assert [s.role for s in rec.require("thermal", "color")] == ["thermal", "color"]
    with pytest.raises(RecordingError, match="unknown stream role 'colour'; roles: color, depth, thermal"):
        rec.require("colour")


def test_missing_stream_error_is_a_lookup_error() -> None:
    rec = Recording("x.mcap", "mcap", {})
    with pytest.raises(LookupError):
        rec.color  # noqa: B018


# --- folder captures ---------------------------------------------------------------------


def _folder(root: Path, streams: dict[str, list[np.ndarray]], ext: str = "png") -> Path:
    lines = ["stream,index,stamp_ns,path"]
    for name, frames in streams.items():
        (root / name).mkdir(parents=True)
        for k, frame in enumerate(frames):
            rel = f"{name}/{k:06d}.{ext}"
            assert cv2.imwrite(str(root / rel), frame)
            lines.append(f"{name},{k},{T0_NS + k * PERIOD_NS},{rel}")
    (root / "timestamps.csv").write_text("\n".join(lines) + "\n")
    return root


def test_folder_capture_of_color_and_depth_only(tmp_path: Path) -> None:
    depth = [np.full((2, 3), 1000 + k, np.uint16) for k in range(2)]
    bgr = [np.ascontiguousarray(f[..., ::-1]) for f in color_frames(2)]
    rec = open_recording(_folder(tmp_path / "cap", {"color": bgr, "depth": depth}))
    assert set(rec.streams) == {"color", "depth"} and rec.unused == ()
    np.testing.assert_array_equal(rec.color.frames, color_frames(2))
    np.testing.assert_array_equal(rec.depth.frames, np.stack(depth))
    assert rec.depth.stamps_ns.tolist() == stamps(2)
    with pytest.raises(MissingStreamError, match=re.escape(
        "no thermal stream; streams present: color from color (png), depth from depth (png); image streams not "
        "used: none\nname the stream to read with --thermal-topic"
    )):
        rec.thermal  # noqa: B018


def test_folder_capture_without_any_role_name(tmp_path: Path) -> None:
    path = _folder(tmp_path / "cap", {"rgb": list(color_frames(1))})
    with pytest.raises(RecordingError, match=re.escape(
        "no stream of timestamps.csv is named color, depth or thermal (streams: rgb); name them with --color-topic"
    )):
        open_recording(path)
    assert open_recording(path, color_topic="rgb").color.topic == "rgb"


def test_real_optris_frames_as_a_thermal_only_folder_capture(shared_data: Path, tmp_path: Path) -> None:
    """The 10 real raw 16-bit frames (382x288) of an Optris camera read back exactly."""
    source = shared_data / "thermal-optris-raw16"
    files = sorted(source.glob("frame*.png"))
    if not files:
        pytest.skip(f"{source} not present")
    capture = tmp_path / "capture"
    (capture / "thermal").mkdir(parents=True)
    lines = ["stream,index,stamp_ns,path"]
    for k, file in enumerate(reversed(files)):  # rows in any order: sorted by stamp on reading
        index = len(files) - 1 - k
        shutil.copy(file, capture / "thermal" / file.name)
        lines.append(f"thermal,{index},{T0_NS + index * 40_000_000},thermal/{file.name}")
    (capture / "timestamps.csv").write_text("\n".join(lines) + "\n")

    rec = open_recording(capture)
    assert rec.format == "folder" and set(rec.streams) == {"thermal"}
    import imagecodecs  # a png decoder other than the reader's OpenCV

    expected = np.stack([imagecodecs.png_decode(f.read_bytes()) for f in files])
    assert expected.dtype == np.uint16 and expected.shape == (10, 288, 382)
    assert rec.thermal.frames.dtype == np.uint16
    np.testing.assert_array_equal(rec.thermal.frames, expected)
    assert rec.thermal.stamps_ns.tolist() == [T0_NS + k * 40_000_000 for k in range(10)]
    assert 2_000 < int(rec.thermal.frames.min()) < int(rec.thermal.frames.max()) < 4_000  # raw counts, README
    with pytest.raises(MissingStreamError, match=re.escape("streams present: thermal from thermal (png)")):
        rec.color  # noqa: B018
