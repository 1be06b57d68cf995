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


def test_info_and_convert_on_s3_with_options(s3_endpoint: str, bucket: str, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    local = tmp_path / "demo.zarr"
    with uwlpd.create_dataset(local, {"name": "demo"}) as writer:
        for i in range(2):
            writer.add_trial(*make_robot(f"r{i}", seed=i))
    for name in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_ENDPOINT_URL"):
        monkeypatch.delenv(name)
    monkeypatch.setenv("AWS_EC2_METADATA_DISABLED", "true")
    monkeypatch.setenv("AWS_SHARED_CREDENTIALS_FILE", os.devnull)
    monkeypatch.setenv("AWS_CONFIG_FILE", os.devnull)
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
