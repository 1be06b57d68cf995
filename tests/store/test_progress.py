"""Store progress: convert, copy and the frame index count their trials."""

from __future__ import annotations

from pathlib import Path

import pytest

import uwlpd
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.progress import ProgressEvent
from uwlpd.store.convert import convert_dataset, copy_trials

from ..progress_checks import completed_task


@pytest.fixture
def source(three_trials: Path) -> Path:
    return three_trials


@pytest.mark.parametrize("name", ["copy.zarr", "copy.h5"])
def test_convert_counts_every_trial(source: Path, tmp_path: Path, name: str) -> None:
    events: list[ProgressEvent] = []
    count = convert_dataset(source, tmp_path / name, progress=events.append)
    mine = completed_task(events, "convert", 3, "trial")
    assert count == 3 and [e.item for e in mine[1:]] == ["r0", "r1", "s0"]
    assert {e.task for e in events} == {"convert"}


def test_copy_and_frame_index_count_their_trials(source: Path, tmp_path: Path, info: DatasetInfo) -> None:
    events: list[ProgressEvent] = []
    with uwlpd.open_dataset(source) as src, uwlpd.create_dataset(tmp_path / "c.zarr", info) as writer:
        assert copy_trials(src, writer, progress=events.append) == 3
        table = src.frame_table(progress=events.append)
    copied = completed_task(events, "copy", 3, "trial")
    assert [e.item for e in copied[1:]] == ["r0", "r1", "s0"]
    indexed = completed_task(events, "frame index", 3, "trial")
    assert [e.item for e in indexed[1:]] == ["r0", "r1", "s0"] and table.n_frames == 5 + 5 + 4
