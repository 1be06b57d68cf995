"""Raw-capture writers by format: one module per format, chosen from :data:`WRITERS`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import RecordingWriter, Topics
from uwlpd.synth.writers.folder import FolderRecordingWriter
from uwlpd.synth.writers.mcap import McapRecordingWriter
from uwlpd.synth.writers.mcap_ros1 import McapRos1RecordingWriter
from uwlpd.synth.writers.rosbag1 import Ros1RecordingWriter

WriterFactory = Callable[[Path, CameraModel, CameraModel, Topics], RecordingWriter]

WRITERS: dict[str, WriterFactory] = {
    "mcap": McapRecordingWriter,
    "mcap-ros1": McapRos1RecordingWriter,
    "ros1": Ros1RecordingWriter,
    "folder": FolderRecordingWriter,
}
"""Writer class by format name: ``mcap`` (ROS 2, cdr), ``mcap-ros1`` (MCAP of ROS 1 messages),
``ros1`` (a ROS 1 bag), ``folder`` (image files and timestamps.csv)."""

RECORDING_NAMES: dict[str, str] = {
    "mcap": "{trial_id}.mcap",
    "mcap-ros1": "{trial_id}.mcap",
    "ros1": "{trial_id}.bag",
    "folder": ".",
}
"""Path of the recording inside its trial directory, by format (``.`` = the directory itself)."""

__all__ = ["RECORDING_NAMES", "WRITERS", "RecordingWriter", "Topics", "WriterFactory"]
