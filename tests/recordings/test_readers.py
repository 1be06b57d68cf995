"""The three readers (MCAP, ROS 1 bag, folder capture), stream choice, sidecars and damaged input."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.recordings import (
    CAMERA_INFO,
    COLOR_TOPIC,
    COMPRESSED,
    DEPTH_TOPIC,
    IMAGE,
    T0_NS,
    THERMAL_TOPIC,
    camera_info,
    color_frames,
    compressed,
    default_streams,
    image,
    msgdef,
    write_mcap,
)
from uwlpd.errors import (
    CorruptRecordingError,
    MetadataError,
    MissingStreamError,
    NoImageStreamsError,
    RecordingError,
)
from uwlpd.meta import RobotTrialMeta, parse_trial_meta
from uwlpd.recordings import READERS, Recording, open_recording
from uwlpd.recordings.cdr import (
    parse_ros1_compressed,
    parse_ros1_image,
    parse_ros2_compressed,
    parse_ros2_image,
)
from uwlpd.synth.robot import (
    ClockParams,
    RobotTrialParams,
    TrialRenderer,
    random_trial_params,
    write_robot_trial,
)
from uwlpd.synth.truth import load_truth

FORMATS = ("mcap", "mcap-ros1", "ros1", "folder")
ROLES = ("color", "depth", "thermal")

# --- one synthetic trial in every format -------------------------------------------------


def _params() -> RobotTrialParams:
    """12 nominal frames at 128x96; color drops frames 2, 5, 6 and depth frame 1 (seed 2)."""
    return random_trial_params(
        0,
        2,
        frames=12,
        scale=0.2,
        color_clock=ClockParams(drop_prob=0.15),
        depth_clock=ClockParams(offset_ns=2_100_000, drop_prob=0.15),
    )


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same trial written as mcap, ros1 and folder: format → trial directory."""
    root = tmp_path_factory.mktemp("recordings")
    return {fmt: write_robot_trial(root / fmt, _params(), fmt) for fmt in FORMATS}


@pytest.fixture(scope="module")
def recordings(trials: dict[str, Path]) -> dict[str, Recording]:
    return {fmt: open_recording(path) for fmt, path in trials.items()}


@pytest.fixture(scope="module")
def generated() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """What the generator renders for each stream: role → (stamps (N,), frames (N, ...))."""
    out: dict[str, tuple[list[int], list[np.ndarray]]] = {role: ([], []) for role in ROLES}
    for fs in TrialRenderer(_params()).frames():
        for role, stamp, frame in (
            ("color", fs.color_stamp_ns, fs.rgb),
            ("depth", fs.depth_stamp_ns, fs.depth_mm),
            ("thermal", fs.thermal_stamp_ns, fs.thermal),
        ):
            if frame is not None:
                out[role][0].append(stamp)
                out[role][1].append(frame)
    return {role: (np.array(s, np.int64), np.stack(f)) for role, (s, f) in out.items()}


def _meta(trial_dir: Path) -> RobotTrialMeta:
    meta = parse_trial_meta(yaml.safe_load((trial_dir / "trial.yaml").read_text()))
    assert isinstance(meta, RobotTrialMeta)
    return meta


def test_generator_drops_frames_in_this_trial(generated: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    assert {role: len(stamps) for role, (stamps, _) in generated.items()} == {
        "color": 9,
        "depth": 11,
        "thermal": 12,
    }
    for _stamps, frames in generated.values():  # frames that change over time and within a frame
        assert frames.std() > 0 and not np.array_equal(frames[0], frames[-1])


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_decodes_to_what_the_generator_rendered(
    fmt: str, recordings: dict[str, Recording], generated: dict[str, tuple[np.ndarray, np.ndarray]]
) -> None:
    """Raw messages and lossless PNG/TIFF: frames and stamps equal, bit for bit."""
    rec = recordings[fmt]
    for role in ROLES:
        stamps, frames = generated[role]
        np.testing.assert_array_equal(rec.streams[role].stamps_ns, stamps, err_msg=f"{fmt} {role} stamps")
        np.testing.assert_array_equal(rec.streams[role].frames, frames, err_msg=f"{fmt} {role} frames")


def test_the_three_formats_agree(recordings: dict[str, Recording]) -> None:
    for role in ROLES:
        for fmt in ("mcap-ros1", "ros1", "folder"):
            np.testing.assert_array_equal(
                recordings[fmt].streams[role].frames, recordings["mcap"].streams[role].frames
            )
            np.testing.assert_array_equal(
                recordings[fmt].streams[role].stamps_ns, recordings["mcap"].streams[role].stamps_ns
            )


@pytest.mark.parametrize("fmt", FORMATS)
def test_shapes_dtypes_and_names(fmt: str, trials: dict[str, Path], recordings: dict[str, Recording]) -> None:
    rec = recordings[fmt]
    meta = _meta(trials[fmt])
    assert meta.color_camera is not None and meta.thermal_camera is not None
    h, w = meta.color_camera.height, meta.color_camera.width
    th, tw = meta.thermal_camera.height, meta.thermal_camera.width
    assert (w, h, tw, th) == (128, 96, 128, 102)
    assert rec.format == {"mcap-ros1": "mcap"}.get(fmt, fmt)
    assert rec.color.frames.shape == (9, h, w, 3) and rec.color.frames.dtype == np.uint8
    assert rec.depth.frames.shape == (11, h, w) and rec.depth.frames.dtype == np.uint16
    assert rec.thermal.frames.shape == (12, th, tw) and rec.thermal.frames.dtype == np.uint16
    for role in ROLES:
        stream = rec.streams[role]
        assert stream.role == role
        assert stream.stamps_ns.dtype == np.int64 and len(stream) == stream.frames.shape[0]
        assert np.all(np.diff(stream.stamps_ns) > 0)
    if fmt == "folder":
        assert {r: (s.topic, s.encoding) for r, s in rec.streams.items()} == {
            "color": ("color", "png"),
            "depth": ("depth", "png"),
            "thermal": ("thermal", "tiff"),
        }
    else:
        assert {r: (s.topic, s.encoding) for r, s in rec.streams.items()} == {
            "color": (COLOR_TOPIC, "rgb8"),
            "depth": (DEPTH_TOPIC, "16UC1"),
            "thermal": (THERMAL_TOPIC, "mono16"),
        }


@pytest.mark.parametrize("fmt", FORMATS)
def test_color_stamps_are_the_truth_file_stamps(
    fmt: str, trials: dict[str, Path], recordings: dict[str, Recording]
) -> None:
    np.testing.assert_array_equal(recordings[fmt].color.stamps_ns, load_truth(trials[fmt]).color_stamp_ns)


@pytest.mark.parametrize("fmt", ["mcap", "mcap-ros1", "ros1"])
def test_camera_info_gives_the_trial_yaml_cameras(
    fmt: str, trials: dict[str, Path], recordings: dict[str, Recording]
) -> None:
    """Same size and intrinsics; trial.yaml's empty distortion is written as five zeros (plumb_bob)."""
    meta = _meta(trials[fmt])
    cameras = recordings[fmt].cameras
    assert set(cameras) == {"color", "thermal"}
    for role, expected in (("color", meta.color_camera), ("thermal", meta.thermal_camera)):
        assert expected is not None
        got = cameras[role]
        assert got.model_dump(exclude={"distortion"}) == expected.model_dump(exclude={"distortion"})
        assert expected.distortion == [] and got.distortion == [0.0] * 5


def test_a_folder_capture_has_no_camera_info(recordings: dict[str, Recording]) -> None:
    assert recordings["folder"].cameras == {}


@pytest.mark.parametrize("fmt", FORMATS)
def test_sidecar_is_the_trial_yaml(
    fmt: str, trials: dict[str, Path], recordings: dict[str, Recording]
) -> None:
    assert recordings[fmt].sidecar == yaml.safe_load((trials[fmt] / "trial.yaml").read_text())


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_a_trial_directory_resolves_to_its_file(
    fmt: str, trials: dict[str, Path], recordings: dict[str, Recording]
) -> None:
    suffix = {"mcap": ".mcap", "ros1": ".bag"}[fmt]
    (file,) = trials[fmt].glob(f"*{suffix}")
    assert recordings[fmt].path == str(file)
    np.testing.assert_array_equal(open_recording(file).thermal.frames, recordings[fmt].thermal.frames)


def test_readers_mapping() -> None:
    assert set(READERS) == {".mcap", ".bag", "dir"}


# --- the direct CDR path against the generic decoder -------------------------------------


def _decoded(path: Path, per_topic: int) -> list[tuple[Any, Any, Any]]:
    """(schema, message, decoded) of the first ``per_topic`` image messages of every topic."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    seen: dict[str, int] = {}
    out = []
    with open(path, "rb") as fh:
        for schema, channel, message, msg in make_reader(
            fh, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            if schema.name in (IMAGE, COMPRESSED) and seen.get(channel.topic, 0) < per_topic:
                seen[channel.topic] = seen.get(channel.topic, 0) + 1
                out.append((schema, message, msg))
    return out


def _assert_same_image(parsed: Any, msg: Any) -> None:
    assert parsed.stamp_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    assert (parsed.height, parsed.width, parsed.step) == (msg.height, msg.width, msg.step)
    assert parsed.encoding == msg.encoding and parsed.bigendian == bool(msg.is_bigendian)
    assert bytes(parsed.data) == bytes(msg.data)


def test_direct_cdr_equals_the_generic_decoder(
    trials: dict[str, Path], recordings: dict[str, Recording]
) -> None:
    (path,) = trials["mcap"].glob("*.mcap")
    rec = recordings["mcap"]
    decoded = _decoded(path, per_topic=3)
    assert len(decoded) == 9
    by_topic = {s.topic: s for s in rec.streams.values()}
    for _schema, message, msg in decoded:
        parsed = parse_ros2_image(message.data, "t")
        _assert_same_image(parsed, msg)
        stream = by_topic[{"rgb8": COLOR_TOPIC, "16UC1": DEPTH_TOPIC, "mono16": THERMAL_TOPIC}[msg.encoding]]
        (index,) = np.flatnonzero(stream.stamps_ns == parsed.stamp_ns)
        dtype = np.uint8 if msg.encoding == "rgb8" else np.uint16
        pixels = np.frombuffer(bytes(msg.data), dtype).reshape(stream.frames.shape[1:])
        np.testing.assert_array_equal(stream.frames[index], pixels)


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "abcd", "abcde", "camera_color_optical_frame"])
@pytest.mark.parametrize("encoding", ["mono8", "rgb8", "16UC1", "bgra8"])
def test_direct_cdr_alignment(tmp_path: Path, frame_id: str, encoding: str) -> None:
    """String lengths move the 4-byte alignment of the fields after them; both paths agree."""
    stamp = T0_NS + 123_456_789
    msgs = [
        image(
            COLOR_TOPIC,
            stamp,
            np.zeros((1, 2), np.uint8),
            encoding,
            step=7,
            payload=bytes(range(14)),
            frame_id=frame_id,
        ),
        compressed("/camera/color/compressed", stamp + 1, "jpeg" + frame_id, b"\x01\x02\x03"),
    ]
    ((_, m1, d1), (_, m2, d2)) = _decoded(write_mcap(tmp_path / "a.mcap", msgs), per_topic=1)
    _assert_same_image(parse_ros2_image(m1.data, "t"), d1)
    parsed = parse_ros2_compressed(m2.data, "t")
    assert parsed.stamp_ns == stamp + 1 and parsed.encoding == d2.format == "jpeg" + frame_id
    assert bytes(parsed.data) == bytes(d2.data) == b"\x01\x02\x03"


def _typestore_image(store: Any, stamp_ns: int, frame_id: str) -> Any:
    time = store.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    kwargs: dict[str, Any] = {"stamp": time, "frame_id": frame_id}
    if "seq" in store.types["std_msgs/msg/Header"].__dataclass_fields__:
        kwargs["seq"] = 7
    hdr = store.types["std_msgs/msg/Header"](**kwargs)
    return store.types[IMAGE](
        header=hdr,
        height=2,
        width=3,
        encoding="16UC1",
        is_bigendian=1,
        step=6,
        data=np.arange(12, dtype=np.uint8),
    )


@pytest.mark.parametrize("little_endian", [True, False])
def test_direct_cdr_reads_both_byte_orders(little_endian: bool) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    raw = bytes(
        store.serialize_cdr(_typestore_image(store, T0_NS + 5, "xyz"), IMAGE, little_endian=little_endian)
    )
    parsed = parse_ros2_image(raw, "t")
    assert (parsed.stamp_ns, parsed.height, parsed.width, parsed.encoding, parsed.bigendian, parsed.step) == (
        T0_NS + 5,
        2,
        3,
        "16UC1",
        True,
        6,
    )
    assert bytes(parsed.data) == bytes(range(12))


def test_direct_ros1_parsers() -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    raw = bytes(store.serialize_ros1(_typestore_image(store, T0_NS + 5, "xyz"), IMAGE))
    parsed = parse_ros1_image(raw, "t")
    assert (parsed.stamp_ns, parsed.height, parsed.width, parsed.encoding, parsed.bigendian, parsed.step) == (
        T0_NS + 5,
        2,
        3,
        "16UC1",
        True,
        6,
    )
    assert bytes(parsed.data) == bytes(range(12))
    hdr = store.types["std_msgs/msg/Header"](
        seq=1, stamp=store.types["builtin_interfaces/msg/Time"](sec=3, nanosec=4), frame_id=""
    )
    msg = store.types[COMPRESSED](header=hdr, format="png", data=np.array([9, 8], np.uint8))
    parsed = parse_ros1_compressed(bytes(store.serialize_ros1(msg, COMPRESSED)), "t")
    assert (parsed.stamp_ns, parsed.encoding, bytes(parsed.data)) == (3_000_000_004, "png", b"\x09\x08")


@pytest.mark.parametrize("cut", [2, 12, 30, 50])
def test_truncated_message_is_corrupt(cut: int) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    raw = bytes(store.serialize_cdr(_typestore_image(store, T0_NS, "frame"), IMAGE))
    assert len(raw) > 50
    with pytest.raises(CorruptRecordingError, match="where-it-is"):
        parse_ros2_image(raw[:cut], "where-it-is")


# --- a hand-built ROS 1 bag --------------------------------------------------------------


def _write_bag(path: Path) -> dict[str, Any]:
    import cv2
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    types = store.types

    def hdr(stamp_ns: int) -> Any:
        time = types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        return types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id="f")

    def img(stamp_ns: int, pixels: np.ndarray, encoding: str) -> bytes:
        msg = types[IMAGE](
            header=hdr(stamp_ns),
            height=pixels.shape[0],
            width=pixels.shape[1],
            encoding=encoding,
            is_bigendian=0,
            step=pixels.strides[0],
            data=np.frombuffer(pixels.tobytes(), np.uint8),
        )
        return bytes(store.serialize_ros1(msg, IMAGE))

    expected: dict[str, Any] = {
        "color": color_frames(2),
        "depth": np.array([[[0, 100, 200], [300, 400, 500]]], np.uint16)
        + np.array([0, 1], np.uint16)[:, None, None],
        "color_stamps": [T0_NS, T0_NS + 33_000_000],
    }
    expected["thermal"] = expected["depth"] + np.uint16(30_000)
    roi = types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    with Writer(path) as writer:
        conns = {
            t: writer.add_connection(t, IMAGE, typestore=store)
            for t in (COLOR_TOPIC, DEPTH_TOPIC, THERMAL_TOPIC)
        }
        info = writer.add_connection("/camera/color/camera_info", CAMERA_INFO, typestore=store)
        comp = writer.add_connection("/usb_cam/compressed", COMPRESSED, typestore=store)
        for k, t in enumerate(expected["color_stamps"]):
            writer.write(conns[COLOR_TOPIC], t, img(t, expected["color"][k], "rgb8"))
            writer.write(conns[DEPTH_TOPIC], t, img(t + 1_000, expected["depth"][k], "16UC1"))
            writer.write(conns[THERMAL_TOPIC], t, img(t + 2_000, expected["thermal"][k], "mono16"))
            cam = types[CAMERA_INFO](
                header=hdr(t),
                height=2,
                width=3,
                distortion_model="plumb_bob",
                D=np.array([0.1, -0.2, 0, 0, 0.0]),
                K=np.array([5.0, 0, 1.5, 0, 6.0, 0.5, 0, 0, 1]),
                R=np.eye(3).ravel(),
                P=np.zeros(12),
                binning_x=0,
                binning_y=0,
                roi=roi,
            )
            writer.write(info, t, bytes(store.serialize_ros1(cam, CAMERA_INFO)))
            _, png = cv2.imencode(".png", np.ascontiguousarray(expected["color"][k][..., ::-1]))
            msg = types[COMPRESSED](header=hdr(t + 5), format="png", data=png.ravel())
            writer.write(comp, t, bytes(store.serialize_ros1(msg, COMPRESSED)))
    return expected


def test_hand_built_ros1_bag_decodes_to_its_input(tmp_path: Path) -> None:
    expected = _write_bag(tmp_path / "hand.bag")
    rec = open_recording(tmp_path / "hand.bag")
    assert rec.format == "ros1" and rec.sidecar is None
    assert {r: s.topic for r, s in rec.streams.items()} == {
        "color": COLOR_TOPIC,
        "depth": DEPTH_TOPIC,
        "thermal": THERMAL_TOPIC,
    }  # the name hint "color" wins
    for role in ROLES:
        np.testing.assert_array_equal(rec.streams[role].frames, expected[role])
    assert rec.color.stamps_ns.tolist() == expected["color_stamps"]
    assert rec.depth.stamps_ns.tolist() == [t + 1_000 for t in expected["color_stamps"]]
    assert rec.thermal.stamps_ns.tolist() == [t + 2_000 for t in expected["color_stamps"]]
    assert set(rec.cameras) == {"color"}
    assert rec.cameras["color"].model_dump() == {
        "width": 3,
        "height": 2,
        "fx": 5.0,
        "fy": 6.0,
        "cx": 1.5,
        "cy": 0.5,
        "distortion": [0.1, -0.2, 0, 0, 0],
    }

    rec = open_recording(tmp_path / "hand.bag", color_topic="/usb_cam/compressed")
    assert rec.color.topic == "/usb_cam/compressed" and rec.color.encoding == "png"
    np.testing.assert_array_equal(rec.color.frames, expected["color"])
    assert rec.color.stamps_ns.tolist() == [t + 5 for t in expected["color_stamps"]]
    assert rec.cameras == {}  # no CameraInfo in /usb_cam


# --- stream choice in hand-built MCAPs ---------------------------------------------------


def test_two_color_topics_ask_for_color_topic(tmp_path: Path) -> None:
    rgb = color_frames(1)[0]
    msgs = [
        *default_streams(("depth", "thermal")),
        image("/left/image", T0_NS, rgb, "rgb8"),
        image("/right/image", T0_NS, rgb[..., ::-1], "bgr8"),
    ]
    path = write_mcap(tmp_path / "two.mcap", msgs)
    with pytest.raises(
        RecordingError, match=r"several color image streams \(/left/image, /right/image\).*--color-topic"
    ):
        open_recording(path)
    rec = open_recording(path, color_topic="/right/image")
    assert rec.color.topic == "/right/image" and rec.color.encoding == "bgr8"
    np.testing.assert_array_equal(rec.color.frames[0], rgb)


def test_name_hint_picks_among_candidates(tmp_path: Path) -> None:
    msgs = [*default_streams(), image("/cam2/image", T0_NS, color_frames(1)[0], "rgb8")]
    rec = open_recording(write_mcap(tmp_path / "hint.mcap", msgs))
    assert rec.color.topic == COLOR_TOPIC


@pytest.mark.parametrize("topic", ["/camera/color/camera_info", "/no/such/topic"])
def test_override_that_is_not_an_image_topic_lists_them(tmp_path: Path, topic: str) -> None:
    msgs = [*default_streams(), camera_info("/camera/color/camera_info", T0_NS, 3, 2, [1.0] * 9, [])]
    path = write_mcap(tmp_path / "x.mcap", msgs)
    listing = ", ".join(sorted([COLOR_TOPIC, DEPTH_TOPIC, THERMAL_TOPIC]))
    with pytest.raises(
        RecordingError,
        match=re.escape(f"--depth-topic '{topic}' is not an image topic; image topics: {listing}"),
    ):
        open_recording(path, depth_topic=topic)


def test_missing_role_names_the_streams_present(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "x.mcap", default_streams(("color", "depth")))
    rec = open_recording(path)
    assert set(rec.streams) == {"color", "depth"} and rec.unused == ()
    with pytest.raises(MissingStreamError) as info:
        rec.thermal  # noqa: B018
    assert str(info.value) == (
        f"{path}: no thermal stream; streams present: color from {COLOR_TOPIC} (rgb8), depth from {DEPTH_TOPIC} "
        "(16UC1); image topics not used: none\nname the topic to read with --thermal-topic"
    )
    assert info.value.roles == ("thermal",)
    assert isinstance(info.value, LookupError) and isinstance(info.value, RecordingError)


def test_camera_info_is_matched_by_namespace(tmp_path: Path) -> None:
    k = [100.0, 0, 1.5, 0, 101.0, 1.0, 0, 0, 1]
    msgs = [
        *default_streams(),
        camera_info("/camera/color/camera_info", T0_NS, 3, 2, k, [0.5]),
        camera_info("/thermal/camera_info", T0_NS, 0, 0, k, []),  # uncalibrated: ignored
        camera_info("/other/camera_info", T0_NS, 3, 2, k, []),
    ]
    rec = open_recording(write_mcap(tmp_path / "x.mcap", msgs))
    assert set(rec.cameras) == {"color"}
    assert rec.cameras["color"].model_dump() == {
        "width": 3,
        "height": 2,
        "fx": 100.0,
        "fy": 101.0,
        "cx": 1.5,
        "cy": 1.0,
        "distortion": [0.5],
    }


# --- sidecars ----------------------------------------------------------------------------


def test_sidecar_stem_yaml_beats_trial_yaml(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "run1.mcap", default_streams())
    assert open_recording(path).sidecar is None
    (tmp_path / "trial.yaml").write_text("trial_id: shared\n")
    assert open_recording(path).sidecar == {"trial_id": "shared"}
    (tmp_path / "run1.yaml").write_text("trial_id: run1\n")
    assert open_recording(path).sidecar == {"trial_id": "run1"}


@pytest.mark.parametrize(("text", "match"), [("a: [1, 2\n", "not valid YAML"), ("- 1\n- 2\n", "mapping")])
def test_bad_sidecar_is_a_metadata_error(tmp_path: Path, text: str, match: str) -> None:
    path = write_mcap(tmp_path / "run1.mcap", default_streams())
    (tmp_path / "trial.yaml").write_text(text)
    with pytest.raises(MetadataError, match=rf"trial\.yaml: .*{match}"):
        open_recording(path)


# --- damaged and wrong input -------------------------------------------------------------


def test_truncated_mcap_is_corrupt(tmp_path: Path, trials: dict[str, Path]) -> None:
    (path,) = trials["mcap"].glob("*.mcap")
    raw = path.read_bytes()
    for name, data in (
        ("half.mcap", raw[: len(raw) // 2]),
        ("tail.mcap", raw[:-3]),
        ("half", raw[: len(raw) // 2]),
    ):
        cut = tmp_path / name
        cut.write_bytes(data)
        with pytest.raises(CorruptRecordingError, match=re.escape(f"{cut}: not a readable MCAP file")):
            open_recording(cut)


def test_truncated_bag_is_corrupt(tmp_path: Path, trials: dict[str, Path]) -> None:
    (path,) = trials["ros1"].glob("*.bag")
    raw = path.read_bytes()
    for frac in (0.5, 0.99):
        cut = tmp_path / f"cut{frac}.bag"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.raises(CorruptRecordingError, match=re.escape(f"{cut}: not a readable ROS 1 bag")):
            open_recording(cut)


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("junk.mcap", "not a readable MCAP"),
        ("junk.bag", "not a readable ROS 1 bag"),
        ("empty.mcap", "not a readable MCAP"),
    ],
)
def test_garbage_with_a_recording_suffix_is_corrupt(tmp_path: Path, name: str, match: str) -> None:
    path = tmp_path / name
    path.write_bytes(b"" if name.startswith("empty") else b"this is not a recording\n" * 20)
    with pytest.raises(CorruptRecordingError, match=re.escape(f"{path}: {match}")):
        open_recording(path)


def test_unknown_file_and_directory_are_not_recordings(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(RecordingError, match=r"notes\.txt: not a recording uwlpd reads"):
        open_recording(tmp_path / "notes.txt")
    with pytest.raises(
        RecordingError,
        match=re.escape("a directory without timestamps.csv, .mcap or .bag is not a recording"),
    ):
        open_recording(tmp_path)
    with pytest.raises(RecordingError, match="no such recording"):
        open_recording(tmp_path / "absent.mcap")


def test_directory_with_two_recordings_asks_for_one(tmp_path: Path) -> None:
    write_mcap(tmp_path / "a.mcap", default_streams())
    shutil.copy(tmp_path / "a.mcap", tmp_path / "b.mcap")
    with pytest.raises(RecordingError, match=r"several recordings \(a.mcap, b.mcap\)"):
        open_recording(tmp_path)


def test_mcap_found_by_magic_without_suffix(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "capture.dat", default_streams())
    assert open_recording(path).format == "mcap"


@pytest.mark.parametrize("name", ["talker.mcap", "cdr_test_0.mcap"])
def test_real_mcaps_without_images(shared_data: Path, name: str) -> None:
    path = shared_data / "ros2-mcap-no-images" / name
    if not path.is_file():
        pytest.skip(f"{path} not present")
    with pytest.raises(NoImageStreamsError, match=f"{name}: no image streams"):
        open_recording(path)


def test_msgdef_has_dependent_types() -> None:
    assert "MSG: std_msgs/Header" in msgdef(IMAGE)


# --- folder captures ---------------------------------------------------------------------


@pytest.fixture
def folder(tmp_path: Path, trials: dict[str, Path]) -> Path:
    """A private copy of the synthetic folder capture."""
    return Path(shutil.copytree(trials["folder"], tmp_path / "capture"))


def _rewrite(folder: Path, edit: Any) -> None:
    table = folder / "timestamps.csv"
    table.write_text("\n".join(edit(table.read_text().splitlines())) + "\n")


def test_folder_missing_image_is_named(folder: Path) -> None:
    _rewrite(folder, lambda lines: [*lines, "color,99,1700000000999000000,color/000099.png"])
    with pytest.raises(CorruptRecordingError, match=r"color/000099.png: missing or not a readable image"):
        open_recording(folder)


@pytest.mark.parametrize("rel", ["../outside.png", "color/../../outside.png", "/etc/hostname"])
def test_folder_path_leaving_the_capture_is_refused(folder: Path, rel: str) -> None:
    (folder.parent / "outside.png").write_bytes((folder / "color" / "000000.png").read_bytes())
    _rewrite(folder, lambda lines: [*lines, f"color,99,1700000000999000000,{rel}"])
    with pytest.raises(CorruptRecordingError, match=re.escape(f"path '{rel}' leaves the capture folder")):
        open_recording(folder)


def test_folder_non_integer_stamp_names_the_line(folder: Path) -> None:
    _rewrite(folder, lambda lines: [*lines[:3], "color,99,12.5,color/000000.png", *lines[3:]])
    with pytest.raises(
        CorruptRecordingError, match=r"timestamps.csv line 4: stamp_ns '12.5' is not an integer"
    ):
        open_recording(folder)


def test_folder_line_number_counts_blank_lines(folder: Path) -> None:
    _rewrite(folder, lambda lines: [lines[0], "", *lines[1:3], "color,99,x,color/000000.png"])
    with pytest.raises(CorruptRecordingError, match=r"line 5: stamp_ns 'x'"):
        open_recording(folder)


def test_folder_row_without_path_is_corrupt(folder: Path) -> None:
    _rewrite(folder, lambda lines: [*lines, "color,99,1700000000999000000"])
    with pytest.raises(CorruptRecordingError, match="line"):
        open_recording(folder)


def test_folder_bad_header_and_empty_table(folder: Path) -> None:
    _rewrite(folder, lambda lines: ["stream,stamp,file", *lines[1:]])
    with pytest.raises(
        CorruptRecordingError, match=re.escape("expected the columns stream,index,stamp_ns,path")
    ):
        open_recording(folder)
    _rewrite(folder, lambda lines: ["stream,index,stamp_ns,path"])
    with pytest.raises(NoImageStreamsError, match=r"timestamps\.csv lists no frames"):
        open_recording(folder)


def test_folder_stream_names_and_override(folder: Path, recordings: dict[str, Recording]) -> None:
    _rewrite(folder, lambda lines: [line.replace("color,", "rgb,", 1) for line in lines])
    rec = open_recording(folder)
    assert set(rec.streams) == {"depth", "thermal"}
    with pytest.raises(
        MissingStreamError,
        match=re.escape("image streams not used:\n  - rgb (timestamps.csv stream): not a role name; read it as one"),
    ):
        rec.color  # noqa: B018
    with pytest.raises(
        RecordingError,
        match=re.escape("no frames of stream 'color' in timestamps.csv; streams: depth, rgb, thermal"),
    ):
        open_recording(folder, color_topic="color")
    rec = open_recording(folder, color_topic="rgb")
    assert rec.color.topic == "rgb"
    np.testing.assert_array_equal(rec.color.frames, recordings["folder"].color.frames)


def test_folder_rows_in_any_order(folder: Path, recordings: dict[str, Recording]) -> None:
    _rewrite(folder, lambda lines: [lines[0], *reversed(lines[1:])])
    rec = open_recording(folder)
    for role in ROLES:
        np.testing.assert_array_equal(
            rec.streams[role].stamps_ns, recordings["folder"].streams[role].stamps_ns
        )
        np.testing.assert_array_equal(rec.streams[role].frames, recordings["folder"].streams[role].frames)
