"""docs/remote.md and docs/rerun.md: the extras they install (present in pyproject.toml and in
this environment), the storage-options snippet and the access error against the suite's S3
server, and the rerun export of a demo trial."""

from __future__ import annotations

import importlib.metadata
import os
import re
import shlex
import shutil
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.docs.markdown import ROOT, commands, exec_snippet, find, runs
from tests.docs.shell import python, subprocess_env, uwlpd


def check_extras(line: str) -> list[str]:
    """A ``pip install 'uwlpd[EXTRA]'`` line (or its comment naming more): every extra it names
    is in pyproject.toml, and every package of it is installed here in a version it allows."""
    from packaging.requirements import Requirement

    extras = re.findall(r"uwlpd\[(\w+)\]", line)
    assert extras, line
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra in extras:
        assert extra in declared, f"pyproject.toml has no extra {extra!r}"
        for spec in declared[extra]:
            requirement = Requirement(spec)
            if requirement.marker is not None and not requirement.marker.evaluate():
                continue
            version = importlib.metadata.version(requirement.name)
            assert requirement.specifier.contains(version, prereleases=True), (extra, spec, version)
    return extras


@runs(("docs/remote.md", "pip install 'uwlpd[s3]'"))
def test_the_s3_and_dask_extras_are_declared_and_installed() -> None:
    assert check_extras(find("docs/remote.md", "pip install 'uwlpd[s3]'").text) == ["s3", "dask"]


@pytest.fixture(scope="module")
def lab_data(workspace: Path, s3_endpoint: str) -> str:
    """A dataset at ``s3://lab-data/pouring/ds.zarr`` on the suite's S3 server: one demo recording
    ingested there (credentials and endpoint from the environment the server's fixture set)."""
    import fsspec

    fsspec.filesystem("s3").mkdirs("lab-data", exist_ok=True)
    demo = workspace / "uwlpd-demo"
    uwlpd(["ingest", str(demo / "raw" / "synth-0000-0000"), "--calibration", str(demo / "calibration" / "calib.json"),
           "-o", "s3://lab-data/pouring/ds.zarr"])
    return "s3://lab-data/pouring/ds.zarr"


@runs(("docs/remote.md", "import uwlpd"))
def test_the_storage_options_snippet_reads_and_creates_on_s3(lab_data: str, s3_endpoint: str,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """The snippet as written, its endpoint the suite's server and ``...`` its credentials."""
    import fsspec

    import uwlpd

    snippet = find("docs/remote.md", "import uwlpd").text
    snippet = snippet.replace("http://minio.lab:9000", s3_endpoint).replace('"..."', '"testing"')
    exec_snippet(snippet, "docs/remote.md", {})
    with uwlpd.open_dataset(lab_data) as ds:
        assert capsys.readouterr().out.strip() == str(ds.trial_ids)
    assert fsspec.filesystem("s3").exists("lab-data/new.zarr/zarr.json")


@runs(("docs/remote.md", "error: cannot access s3://lab-data"))
def test_the_access_error_is_what_the_cli_prints_without_credentials(lab_data: str, s3_endpoint: str,
                                                                     tmp_path: Path) -> None:
    env = subprocess_env(HOME=str(tmp_path), AWS_ENDPOINT_URL=s3_endpoint, AWS_EC2_METADATA_DISABLED="true")
    for name in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_SESSION_TOKEN", "AWS_PROFILE"):
        env.pop(name, None)
    done = python(["-m", "uwlpd.cli", "info", lab_data], env=env)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.rstrip("\n") == find("docs/remote.md", "error: cannot access s3://lab-data").text.rstrip("\n")


@runs(("docs/rerun.md", "pip install 'uwlpd[rerun]'"))
def test_the_rerun_export_writes_a_recording_rerun_reads(room: Callable[..., Path]) -> None:
    rerun = pytest.importorskip("rerun")
    where = room("rerun")
    install, export, view = commands(find("docs/rerun.md", "pip install 'uwlpd[rerun]'").text)
    assert check_extras(shlex.join(install)) == ["rerun"]
    assert importlib.metadata.version("rerun-sdk").startswith("0.41.")  # the comment's "rerun-sdk 0.41.x"
    uwlpd(export)
    assert view == ["rerun", "trial.rrd"] and (where / "trial.rrd").is_file()
    # The viewer is a GUI; what it would open is checked with rerun's own reader, and the
    # viewer's command is there beside this interpreter.
    assert shutil.which("rerun", path=os.path.dirname(sys.executable)), "no rerun command in the venv"
    entities = {chunk.entity_path for chunk in rerun.chunk.RrdReader(str(where / "trial.rrd")).stream()}
    assert {"/camera/color", "/camera/depth", "/camera/liquid"} <= entities, entities
