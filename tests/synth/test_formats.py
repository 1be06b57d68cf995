"""Recordings open with the plain readers of each format and carry what DESIGN.md says."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.typesys import Stores, get_typestore

from uwlpd.meta import RobotTrialMeta, parse_trial_meta
from uwlpd.synth import Topics, load_truth

T = Topics()
IMAGE_TOPICS = {T.color: ("rgb8", 3), T.depth: ("16UC1", 2), T.thermal: ("mono16", 2)}


def _meta(trial_dir: Path) -> RobotTrialMeta:
    meta = parse_trial_meta(yaml.safe_load((trial_dir / "trial.yaml").read_text()))
    assert isinstance(meta, RobotTrialMeta)
    return meta


def test_mcap_opens_with_plain_reader_and_decodes(tiny_recordings: dict[str, Path]) -> None:
    trial = tiny_recordings["mcap"]
    meta = _meta(trial)
    assert meta.color_camera is not None and meta.thermal_camera is not None
    stamps: dict[str, list[int]] = {}
    with open(trial / "tiny.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, _message, msg in reader.iter_decoded_messages():
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            stamps.setdefault(channel.topic, []).append(stamp)
            if channel.topic in IMAGE_TOPICS:
                assert schema.name == "sensor_msgs/msg/Image"
                encoding, _ = IMAGE_TOPICS[channel.topic]
                assert msg.encoding == encoding
                cam = meta.thermal_camera if channel.topic == T.thermal else meta.color_camera
                assert (msg.width, msg.height) == (cam.width, cam.height)
                assert len(msg.data) == msg.step * msg.height
            else:
                assert schema.name == "sensor_msgs/msg/CameraInfo"
                cam = meta.thermal_camera if channel.topic == T.thermal_info else meta.color_camera
                assert list(msg.k) == [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
    assert set(stamps) == {T.color, T.depth, T.thermal, T.color_info, T.thermal_info}
    for topic_stamps in stamps.values():
        assert np.all(np.diff(topic_stamps) > 0)
    truth = load_truth(trial)
    assert stamps[T.color] == truth.color_stamp_ns.tolist()


def test_mcap_streams_have_own_clocks(tiny_recordings: dict[str, Path]) -> None:
    with open(tiny_recordings["mcap"] / "tiny.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    first: dict[str, int] = {}
    with open(tiny_recordings["mcap"] / "tiny.mcap", "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            first.setdefault(channel.topic, message.log_time)
    offsets_ms = {(first[t] - first[T.color]) / 1e6 for t in (T.depth, T.thermal)}
    assert all(1.0 < abs(o) < 20.0 for o in offsets_ms)


def test_ros1_bag_opens_with_rosbags(tiny_recordings: dict[str, Path]) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    counts: dict[str, int] = {}
    with Ros1Reader(tiny_recordings["ros1"] / "tiny.bag") as reader:
        for conn, _stamp, raw in reader.messages():
            msg = store.deserialize_ros1(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == T.depth:
                depth = msg.data.view(np.uint16).reshape(msg.height, msg.width)
                assert msg.encoding == "16UC1" and depth.max() > 300
            if conn.topic == T.thermal_info:
                assert msg.width == 160 and msg.height == 128
    assert set(counts) == {T.color, T.depth, T.thermal, T.color_info, T.thermal_info}
    assert counts[T.color] == counts[T.color_info] == len(load_truth(tiny_recordings["ros1"]).color_stamp_ns)


def test_mcap_ros1_holds_the_bag_messages(tiny_recordings: dict[str, Path]) -> None:
    """Profile ros1; channels in message encoding ros1 with ROS 1 schema names and full
    definitions; every message byte for byte the one the bag writer stores, log time 1.8 ms after the stamp."""
    with Ros1Reader(tiny_recordings["ros1"] / "tiny.bag") as reader:
        bag = {}
        for conn, _stamp, raw in reader.messages():
            bag.setdefault(conn.topic, []).append(bytes(raw))
    messages: dict[str, list[bytes]] = {}
    with open(tiny_recordings["mcap-ros1"] / "tiny.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros1"
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "ros1" and schema is not None and schema.encoding == "ros1msg"
            info = channel.topic in (T.color_info, T.thermal_info)
            assert schema.name == ("sensor_msgs/CameraInfo" if info else "sensor_msgs/Image")
            assert b"\nMSG: std_msgs/Header\n" in schema.data
            msg = get_typestore(Stores.ROS1_NOETIC).deserialize_ros1(message.data, schema.name.replace("/", "/msg/"))
            assert message.log_time == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec + 1_800_000
            messages.setdefault(channel.topic, []).append(bytes(message.data))
    assert messages == bag


def test_folder_layout(tiny_recordings: dict[str, Path]) -> None:
    trial = tiny_recordings["folder"]
    _meta(trial)
    with open(trial / "timestamps.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert set(rows[0]) == {"stream", "index", "stamp_ns", "path"}
    for row in rows:
        img = cv2.imread(str(trial / row["path"]), cv2.IMREAD_UNCHANGED)
        assert img is not None
        if row["stream"] == "color":
            assert row["path"].endswith(".png") and img.shape == (120, 160, 3) and img.dtype == np.uint8
        elif row["stream"] == "depth":
            assert row["path"].endswith(".png") and img.shape == (120, 160) and img.dtype == np.uint16
        else:
            assert row["path"].endswith(".tiff") and img.shape == (128, 160) and img.dtype == np.uint16
            temp_c = img * 0.01 - 273.15
            assert 15.0 < np.median(temp_c) < 30.0
    color = [int(r["stamp_ns"]) for r in rows if r["stream"] == "color"]
    assert color == load_truth(trial).color_stamp_ns.tolist()


def test_formats_hold_the_same_frames(tiny_recordings: dict[str, Path]) -> None:
    with open(tiny_recordings["mcap"] / "tiny.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        mcap_thermal = [
            np.frombuffer(m.data, np.uint16).reshape(m.height, m.width)
            for _s, _c, _m, m in reader.iter_decoded_messages(topics=[T.thermal])
        ]
    folder = sorted((tiny_recordings["folder"] / "thermal").glob("*.tiff"))
    assert len(folder) == len(mcap_thermal)
    assert np.array_equal(cv2.imread(str(folder[0]), cv2.IMREAD_UNCHANGED), mcap_thermal[0])
