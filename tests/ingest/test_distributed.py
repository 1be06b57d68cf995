"""A Dask cluster of separate processes writing to an S3 API: paths resolved, storage options carried.

The scheduler and the worker are real ``dask scheduler`` / ``dask worker`` processes on 127.0.0.1;
the worker runs in another working directory with an environment that has no AWS variables, so
what it knows of the store it can only have from the storage options the client ships.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import uwlpd
from uwlpd.errors import IngestError, StorageAccessError
from uwlpd.ingest.batch import IngestOptions, ingest

REPO = Path(__file__).resolve().parents[2]
AWS_VARIABLES = ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_DEFAULT_REGION", "AWS_ENDPOINT_URL",
                 "AWS_SESSION_TOKEN", "AWS_PROFILE")
NO_AWS_FILES = {"AWS_EC2_METADATA_DISABLED": "true", "AWS_CONFIG_FILE": os.devnull,
                "AWS_SHARED_CREDENTIALS_FILE": os.devnull}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``tcp://127.0.0.1:PORT`` of a ``dask scheduler`` with one ``dask worker`` (own cwd, no AWS env)."""
    distributed = pytest.importorskip("distributed")
    dask = Path(sys.executable).parent / "dask"
    if not dask.exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    elsewhere = tmp_path_factory.mktemp("worker-cwd")
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(elsewhere), "PYTHONPATH": str(REPO),
           **NO_AWS_FILES}
    logs = elsewhere / "logs.txt"
    with open(logs, "wb") as log:
        procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                   "--no-dashboard"], cwd=elsewhere, env=env, stdout=log, stderr=log)]
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard", "--local-directory", str(elsewhere / "dask")],
                                      cwd=elsewhere, env=env, stdout=log, stderr=log))
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with distributed.Client(address, timeout=5) as client:  # type: ignore[attr-defined]
                    client.wait_for_workers(1, timeout=60)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                    pytest.fail(f"dask cluster did not start:\n{logs.read_text()[-3000:]}")
                time.sleep(1)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture
def no_aws_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """The client process, too, without AWS variables or files: credentials only from options."""
    for name in AWS_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    for name, value in NO_AWS_FILES.items():
        monkeypatch.setenv(name, value)


def _relative_inputs(recordings: list[Path], calibration: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[
        list[str], str]:
    """Work in the recordings' folder and name the recordings and the calibration relative to it."""
    here = recordings[0].parent
    monkeypatch.chdir(here)
    return [os.path.relpath(p, here) for p in recordings[:2]], os.path.relpath(calibration, here)


def test_dask_workers_elsewhere_write_to_s3_with_storage_options(
        scheduler: str, s3_endpoint: str, bucket: str, recordings: list[Path], calibration: Path,
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, no_aws_env: None) -> None:
    local = tmp_path / "local.zarr"
    ingest([str(p) for p in recordings[:2]], str(calibration), str(local))
    paths, calib = _relative_inputs(recordings, calibration, monkeypatch)
    assert not any(os.path.isabs(p) for p in paths) and not os.path.isabs(calib)
    options = {"endpoint_url": s3_endpoint, "key": "testing", "secret": "testing"}
    url = f"{bucket}/ds.zarr"
    report = ingest(paths, calib, url, IngestOptions(scheduler=scheduler, storage_options=options))
    assert [o.status for o in report.outcomes] == ["written", "written"]
    with uwlpd.open_dataset(url, storage_options=options) as remote, uwlpd.open_dataset(local) as expected:
        assert remote.trial_ids == expected.trial_ids and len(remote.trial_ids) == 2
        for tid in expected.trial_ids:
            np.testing.assert_array_equal(remote.trials[tid].labels.liquid[:], expected.trials[tid].labels.liquid[:])
        assert remote.catalog_is_current()
    assert "testing" not in repr(IngestOptions(storage_options=options))


def test_workers_without_credentials_fail_with_a_typed_error_naming_the_url(
        scheduler: str, s3_endpoint: str, bucket: str, recordings: list[Path], calibration: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The client has credentials in its environment, the worker has none and none are shipped."""
    paths, calib = _relative_inputs(recordings, calibration, monkeypatch)
    url = f"{bucket}/ds.zarr"
    with pytest.raises(IngestError) as err:
        ingest(paths, calib, url, IngestOptions(scheduler=scheduler, keep_going=True,
                                                storage_options={"endpoint_url": s3_endpoint}))
    failed = err.value.report.failed  # type: ignore[attr-defined]
    assert len(failed) == 2
    for outcome in failed:
        assert outcome.error.startswith(f"StorageAccessError: cannot access {url}:"), outcome.error
        assert "NoCredentialsError" in outcome.error and "unexpected error" not in outcome.error


def test_client_without_credentials_gets_a_typed_error_naming_the_url(
        s3_endpoint: str, bucket: str, recordings: list[Path], calibration: Path, no_aws_env: None) -> None:
    url = f"{bucket}/nocred.zarr"
    options = {"endpoint_url": s3_endpoint, "skip_instance_cache": True}
    with pytest.raises(StorageAccessError, match=f"cannot access {url}"):
        ingest([str(recordings[0])], str(calibration), url, IngestOptions(storage_options=options))
    with pytest.raises(StorageAccessError, match=f"cannot access {url}"):
        uwlpd.open_dataset(url, storage_options=options)
