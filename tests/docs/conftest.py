"""The workspace the docs' commands run in: what a newcomer has after ``uwlpd demo``.

The demo is made once per session (``run_demo`` with fewer frames than ``uwlpd demo``'s 60, and
one ingest process), at ``WORKSPACE/uwlpd-demo`` as ``uwlpd demo`` writes it. Each test works in
a room of its own under the workspace (``room``), which sees the demo as ``uwlpd-demo/``, so the
names the docs use (``uwlpd-demo/dataset.zarr``, ``synth-0000-0001``) exist as written.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

DEMO_FRAMES = 40
"""Frames per demo recording: enough for the README's ``trial.color[10:20]`` and for one
32-frame window of docs/models.md's ``SequenceDataset`` after sync drops a frame or two."""


@pytest.fixture(scope="session")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding ``uwlpd-demo/`` as ``uwlpd demo`` makes it (fewer frames)."""
    from uwlpd.demo import run_demo

    root = tmp_path_factory.mktemp("docs")
    run_demo(str(root / "uwlpd-demo"), frames=DEMO_FRAMES, workers=1)
    return root


@pytest.fixture
def room(workspace: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[..., Path]:
    """``room(name, *links)``: a fresh folder under the workspace, made the working directory.

    ``uwlpd-demo`` is linked into it, and each of ``links`` (paths relative to the workspace,
    made by an earlier room or fixture) is linked under its own name.
    """
    def make(name: str, *links: str) -> Path:
        path = workspace / "rooms" / name
        shutil.rmtree(path, ignore_errors=True)
        path.mkdir(parents=True)
        for link in ("uwlpd-demo", *links):
            (path / Path(link).name).symlink_to(workspace / link)
        monkeypatch.chdir(path)
        return path
    return make


@pytest.fixture(scope="session")
def demo_dataset(workspace: Path) -> str:
    """The demo's dataset, as an absolute path."""
    return os.fspath(workspace / "uwlpd-demo" / "dataset.zarr")
