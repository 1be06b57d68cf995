"""--storage-option / --storage-options-file: parsed, passed to the store, never echoed."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

import uwlpd
from tests.conftest import make_robot
from uwlpd.cli.common import UserError, parse_storage_options
from uwlpd.cli.main import cli


def test_options_merge_file_then_flags(tmp_path: Path) -> None:
    path = tmp_path / "s3.json"
    path.write_text(json.dumps({"key": "k", "client_kwargs": {"region_name": "eu-west-1"}, "anon": False}))
    got = parse_storage_options(["anon=true", "endpoint_url=http://x:9000"], str(path))
    assert got == {"key": "k", "client_kwargs": {"region_name": "eu-west-1"}, "anon": True,
                   "endpoint_url": "http://x:9000"}
    with pytest.raises(UserError, match="not KEY=VALUE"):
        parse_storage_options(["secret"])
    path.write_text("[1, 2]")
    with pytest.raises(UserError, match="JSON object"):
        parse_storage_options([], str(path))


def _two_trials(path: Path) -> Path:
    """A local dataset of two robot trials, ``r0`` and ``r1``."""
    with uwlpd.create_dataset(path, {"name": "demo"}) as writer:
        for i in range(2):
            writer.add_trial(*make_robot(f"r{i}", seed=i))
    return path


def _only_flags(monkeypatch: pytest.MonkeyPatch) -> None:
    """No S3 credentials or endpoint in the environment or in files: only the -s flags give them."""
    for name in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_ENDPOINT_URL"):
        monkeypatch.delenv(name)
    monkeypatch.setenv("AWS_EC2_METADATA_DISABLED", "true")
    monkeypatch.setenv("AWS_SHARED_CREDENTIALS_FILE", os.devnull)
    monkeypatch.setenv("AWS_CONFIG_FILE", os.devnull)


def test_info_and_convert_on_s3_with_options(s3_endpoint: str, bucket: str, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    local = _two_trials(tmp_path / "demo.zarr")
    _only_flags(monkeypatch)
    url = f"{bucket}/demo.zarr"
    flags = ["-s", f"endpoint_url={s3_endpoint}", "-s", "key=testing", "-s", "secret=sekrit-but-accepted"]
    runner = CliRunner()
    result = runner.invoke(cli, ["convert", str(local), url, *flags])
    assert result.exit_code == 0, result.output
    assert "sekrit" not in result.output
    result = runner.invoke(cli, ["info", url, "--json", *flags])
    assert result.exit_code == 0, result.output
    with uwlpd.open_dataset(local) as ds:
        assert json.loads(result.output)["trials"] == len(ds.trial_ids)
    result = runner.invoke(cli, ["validate", url, "--json", *flags])
    assert result.exit_code == 0 and json.loads(result.output)["valid"] is True, result.output
    assert json.loads(result.output)["trials"] == 2
    result = runner.invoke(cli, ["query", url, 'trial_id == "r1"', "--format", "ids", *flags])
    assert result.exit_code == 0 and result.output.split() == ["r1"], result.output
    result = runner.invoke(cli, ["query", url, 'frame == 0', "--frames", "--format", "ids", *flags])
    assert result.exit_code == 0 and result.output.splitlines() == ["r0 0", "r1 0"], result.output
    result = runner.invoke(cli, ["info", url, "-s", f"endpoint_url={s3_endpoint}", "-s", "skip_instance_cache=true"])
    assert result.exit_code == 1
    assert f"error: cannot access {url}" in result.output and "NoCredentialsError" in result.output


def test_ingest_sim_and_show_on_s3_with_options(s3_endpoint: str, bucket: str, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    runner = CliRunner()
    made = runner.invoke(cli, ["synth", "sim", str(tmp_path / "renders"), "--renders", "2", "--frames", "6",
                               "--size", "64x48"])
    assert made.exit_code == 0, made.output
    renders = made.stdout.split()
    _only_flags(monkeypatch)
    url = f"{bucket}/sim.zarr"
    flags = ["-s", f"endpoint_url={s3_endpoint}", "-s", "key=testing", "-s", "secret=sekrit-but-accepted"]
    result = runner.invoke(cli, ["ingest-sim", *renders, "-o", url, *flags])
    assert result.exit_code == 0, result.output
    assert "2 written" in result.output and "sekrit" not in result.output
    options = {"endpoint_url": s3_endpoint, "key": "testing", "secret": "x"}
    with uwlpd.open_dataset(url, storage_options=options) as ds:
        assert ds.trial_ids == sorted(Path(r).name for r in renders)
        trial_id, frames = ds.trial_ids[1], len(ds.trials[ds.trial_ids[1]])
    assert frames == 6
    png = tmp_path / "frame.png"
    result = runner.invoke(cli, ["show", url, trial_id, "--frame", "2", "-o", str(png), *flags])
    assert result.exit_code == 0 and result.output.strip() == f"wrote {png}", result.output
    assert png.read_bytes().startswith(b"\x89PNG")
    result = runner.invoke(cli, ["show", url, trial_id, "-o", str(tmp_path / "no.png"),
                                 "-s", f"endpoint_url={s3_endpoint}", "-s", "skip_instance_cache=true"])
    assert result.exit_code == 1 and "NoCredentialsError" in result.output  # the options are what reached S3
    assert not (tmp_path / "no.png").exists()


def test_release_diff_on_s3_with_options(s3_endpoint: str, bucket: str, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from uwlpd.release import build_release, publish_release

    local = _two_trials(tmp_path / "ds.zarr")
    build_release(local, tmp_path / "v1", "1.0.0")
    with uwlpd.DatasetWriter.open(local) as writer:
        writer.add_trial(*make_robot("r2", seed=2))
    build_release(local, tmp_path / "v2", "1.1.0", parent=tmp_path / "v1")
    for version in ("v1", "v2"):
        publish_release(tmp_path / version, f"{bucket}/{version}")  # with the environment's credentials
    _only_flags(monkeypatch)
    flags = ["--storage-options-file", str(tmp_path / "s3.json"), "-s", "secret=sekrit-but-accepted"]
    (tmp_path / "s3.json").write_text(json.dumps({"endpoint_url": s3_endpoint, "key": "testing"}))
    result = CliRunner().invoke(cli, ["release", "diff", f"{bucket}/v1", f"{bucket}/v2", "--json", *flags])
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    assert (got["a_version"], got["b_version"], got["added"], got["unchanged"]) == ("1.0.0", "1.1.0", ["r2"], 2)
    result = CliRunner().invoke(cli, ["release", "diff", str(tmp_path / "v1"), f"{bucket}/v1", *flags])
    assert result.exit_code == 0 and "0 added, 0 removed, 0 changed, 2 unchanged" in result.output, result.output
    no_keys = ["-s", f"endpoint_url={s3_endpoint}", "-s", "skip_instance_cache=true"]
    result = CliRunner().invoke(cli, ["release", "diff", f"{bucket}/v1", f"{bucket}/v2", *no_keys])
    assert result.exit_code == 1 and result.output.startswith("error: "), result.output  # no key: refused
