"""Raw robot recordings: readers by format, ``open_recording`` and synchronisation."""

from uwlpd.recordings.base import ImageStream, Recording
from uwlpd.recordings.open import READERS, open_recording

__all__ = ["READERS", "ImageStream", "Recording", "open_recording"]
