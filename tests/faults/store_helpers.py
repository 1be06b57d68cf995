"""Helpers of the store's fault tests: the CLI in a subprocess, trees of files, small datasets."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import uwlpd
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.examples import robot_arrays, robot_meta

ROOT = Path(__file__).resolve().parents[2]
LOCK_MESSAGE = "is being written by pid"


def cli_command(*args: str) -> list[str]:
    """``python -m uwlpd.cli ARGS`` run with this checkout first on the path."""
    return [sys.executable, "-m", "uwlpd.cli", *args]


def cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def start(*args: str) -> subprocess.Popen[str]:
    """The CLI in a subprocess (its own session, so a kill reaches its workers), output captured."""
    return subprocess.Popen(cli_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=cli_env(), start_new_session=True)


def tree(path: Path) -> list[str]:
    """Every file and directory under ``path``, relative, sorted (hidden ones included)."""
    out = []
    for root, dirs, files in os.walk(path):
        for name in dirs + files:
            out.append(str((Path(root) / name).relative_to(path)))
    return sorted(out)


def hidden_entries(path: Path) -> list[str]:
    """Entries of :func:`tree` whose last part starts with a dot."""
    return [p for p in tree(path) if Path(p).name.startswith(".")]


def make_dataset(path: Path, trials: int, frames: int = 40, height: int = 12, width: int = 16) -> dict[str, int]:
    """A robot dataset of ``trials`` trials (seeded); returns trial id -> frames."""
    with uwlpd.create_dataset(path, DatasetInfo(name="faults", version="1.0.0")) as writer:
        for i in range(trials):
            rng = np.random.default_rng(i)
            writer.add_trial(robot_meta(f"t{i:02d}", rng), robot_arrays(frames, height, width, seed=i))
    return {f"t{i:02d}": frames for i in range(trials)}
