"""Raw-capture writers by format: one module per format, chosen from :data:`WRITERS`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import RecordingWriter, Topics
from uwlpd.synth.writers.folder import FolderRecordingWriter
from uwlpd.synth.writers.mcap import McapRecordingWriter
from uwlpd.synth.writers.rosbag1 import Ros1RecordingWriter

WriterFactory = Callable[[Path, CameraModel, CameraModel, Topics], RecordingWriter]

WRITERS: dict[str, WriterFactory] = {
    "mcap": McapRecordingWriter,
    "ros1": Ros1RecordingWriter,
    "folder": FolderRecordingWriter,
}
"""Writer class by format name."""

RECORDING_NAMES: dict[str, str] = {"mcap": "{trial_id}.mcap", "ros1": "{trial_id}.bag", "folder": "."}
"""Path of the recording inside its trial directory, by format (``.`` = the directory itself)."""

__all__ = ["RECORDING_NAMES", "WRITERS", "RecordingWriter", "Topics", "WriterFactory"]
