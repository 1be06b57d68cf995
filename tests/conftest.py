"""Shared fixtures: generated trials and datasets in tmp_path, the shared real data folder."""

from __future__ import annotations

import hashlib
import logging
import os
import socket
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.examples import robot_arrays, robot_meta, sim_arrays, sim_meta

SHARED_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"

BACKENDS = {"zarr": "ds.zarr", "hdf5": "ds.h5"}


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data``; tests using it skip cleanly where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real outside data not found at {SHARED_DATA}")
    return SHARED_DATA.resolve()


@pytest.fixture(params=sorted(BACKENDS))
def backend_name(request: pytest.FixtureRequest) -> str:
    """Each storage backend in turn."""
    return str(request.param)


@pytest.fixture
def dataset_path(tmp_path: Path, backend_name: str) -> Path:
    """Where a dataset of the current backend goes."""
    return tmp_path / BACKENDS[backend_name]


@pytest.fixture
def info() -> DatasetInfo:
    return DatasetInfo(name="test", version="1.2.3", citation="Schenck & Fox 2017")


def make_robot(trial_id: str, seed: int = 0, frames: int = 5, **variables: Any) -> tuple[Any, dict[str, np.ndarray]]:
    """A robot TrialMeta and its arrays (small: 12x16 color, 12x16 thermal)."""
    rng = np.random.default_rng(seed)
    return robot_meta(trial_id, rng, **variables), robot_arrays(frames, 12, 16, seed=seed)


def make_sim(trial_id: str, seed: int = 0, frames: int = 4) -> tuple[Any, dict[str, np.ndarray]]:
    """A sim TrialMeta and its arrays (small)."""
    rng = np.random.default_rng(seed)
    return sim_meta(trial_id, rng), sim_arrays(frames, 12, 16, seed=seed)


@pytest.fixture
def three_trials(tmp_path: Path, info: DatasetInfo) -> Path:
    """A Zarr dataset of two small robot trials (``r0``, ``r1``) and one simulated (``s0``)."""
    from uwlpd.store.dataset import create_dataset

    path = tmp_path / "three.zarr"
    with create_dataset(path, info) as writer:
        writer.add_trial(*make_robot("r0"))
        writer.add_trial(*make_robot("r1", seed=1))
        writer.add_trial(*make_sim("s0"))
    return path


@pytest.fixture
def hf(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Any:
    """``datasets`` offline, with its caches in ``tmp_path``."""
    for name in ("HF_DATASETS_OFFLINE", "HF_HUB_OFFLINE"):
        monkeypatch.setenv(name, "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    monkeypatch.setenv("HF_DATASETS_CACHE", str(tmp_path / "hf-cache"))
    datasets = pytest.importorskip("datasets")
    monkeypatch.setattr(datasets.config, "HF_DATASETS_OFFLINE", True)
    monkeypatch.setattr(datasets.config, "HF_HUB_OFFLINE", True)
    return datasets


@pytest.fixture
def robot_trial() -> Callable[..., tuple[Any, dict[str, np.ndarray]]]:
    """Factory: ``robot_trial(trial_id, seed=0, frames=5, **variables)``."""
    return make_robot


@pytest.fixture
def sim_trial() -> Callable[..., tuple[Any, dict[str, np.ndarray]]]:
    """Factory: ``sim_trial(trial_id, seed=0, frames=4)``."""
    return make_sim


def tree_digest(path: Path) -> dict[str, str]:
    """sha256 of every file under ``path`` (or of ``path`` itself if it is a file)."""
    if path.is_file():
        return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()}
    out = {}
    for root, _dirs, files in os.walk(path):
        for name in files:
            full = Path(root) / name
            out[str(full.relative_to(path))] = hashlib.sha256(full.read_bytes()).hexdigest()
    return out


@pytest.fixture
def digest() -> Callable[[Path], dict[str, str]]:
    return tree_digest


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture(scope="session")
def s3_endpoint() -> Iterator[str]:
    """A real S3 API (moto's server) on 127.0.0.1, configured through the AWS environment."""
    pytest.importorskip("s3fs")
    server_module = pytest.importorskip("moto.server")
    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    port = _free_port()
    server = server_module.ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    endpoint = f"http://127.0.0.1:{port}"
    env = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing",
           "AWS_DEFAULT_REGION": "us-east-1", "AWS_ENDPOINT_URL": endpoint}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield endpoint
    finally:
        server.stop()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture
def bucket(s3_endpoint: str) -> str:
    """A new, empty bucket on the local S3 server: ``s3://<name>``."""
    import fsspec

    name = f"uwlpd-{uuid.uuid4().hex[:10]}"
    fsspec.filesystem("s3").mkdir(name)
    return f"s3://{name}"
