"""The CLI: commands work, user errors give a clean message and a non-zero exit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import zarr
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


def test_version() -> None:
    code, out, _ = run("--version")
    assert code == 0 and uwlpd.__version__ in out


def test_info(ds: Path) -> None:
    code, out, _ = run("info", str(ds))
    assert code == 0
    assert "trials:       3" in out and "robot trials by variable (2)" in out
    assert "source      cup: 1, mug: 1" in out


def test_query_formats(ds: Path) -> None:
    code, out, _ = run("query", str(ds), 'source == "mug" and domain == "robot"', "--format", "ids")
    assert code == 0 and out.split() == ["r0"]
    code, out, _ = run("query", str(ds), "fill >= 60 and domain == 'robot'", "--format", "json")
    assert [r["trial_id"] for r in json.loads(out)] == ["r0", "r1"]
    code, out, _ = run("query", str(ds), 'domain == "robot"')
    assert out.splitlines()[0].split()[:3] == ["trial_id", "domain", "source"] and "(2 trials)" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("query", "{ds}", "fill >= 60; DROP TABLE x"), "position 10"),
        (("query", "{ds}", "souce == 'mug'"), "source"),
        (("info", "{tmp}/missing.zarr"), "no dataset at"),
        (("validate", "{tmp}"), "not a"),
        (("convert", "{ds}", "{ds}"), "same"),
    ],
)
def test_user_errors_are_clean(ds: Path, tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    code, out, err = run(*(a.format(ds=ds, tmp=tmp_path) for a in args))
    assert code == 1
    assert err.startswith("error: ") and message in err
    assert "Traceback" not in err + out


def test_validate_exit_codes(ds: Path) -> None:
    code, out, _ = run("validate", str(ds))
    assert code == 0 and "is valid: 3 trials" in out
    del zarr.open_group(ds, mode="r+")["trials/r1/depth"]
    code, _, err = run("validate", str(ds))
    assert code == 1 and "array(s) 'depth' were committed but are missing" in err and "3 problem(s)" in err
    assert f"{ds}/trials/r1/depth/zarr.json: missing" in err and f"{ds}/trials/r1/depth/c/0/0/0: missing" in err


def test_convert(ds: Path, tmp_path: Path) -> None:
    code, out, _ = run("convert", str(ds), str(tmp_path / "c.h5"))
    assert code == 0 and "converted 3 trials" in out
    with uwlpd.open_dataset(tmp_path / "c.h5") as h5:
        assert h5.format == "hdf5" and h5.trial_ids == ["r0", "r1", "s0"]


def test_schemas_check(tmp_path: Path) -> None:
    code, _, err = run("schemas", "--check", str(tmp_path))
    assert code == 1 and "out of date" in err
    assert run("schemas", "--write", str(tmp_path))[0] == 0
    assert run("schemas", "--check", str(tmp_path))[0] == 0


def test_demo(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    code, stdout, _ = run("demo", "-o", str(out), "--trials", "2", "--frames", "40", "--workers", "1")
    assert code == 0
    stages = [line for line in stdout.splitlines() if line.startswith("- ")]  # one line per finished stage
    assert stages[0] == f"- wrote 2 synthetic recordings under {out / 'raw'}" and stages[1].startswith("- calibrated: ")
    written = r"- ingested synth-\d+-\d+: written \(\d+ frames, "
    assert len(stages) == 4 and all(re.match(written, s) for s in stages[2:]), stages
    assert "matching trials" in stdout and str(out / "dataset.zarr") in stdout
    with uwlpd.open_dataset(out / "dataset.zarr") as ds:
        assert len(ds.trial_ids) == 2 and ds.calibration_ids
        assert ds.trials[ds.trial_ids[0]].labels.liquid[:].any()  # fill 90: there is liquid
    assert (out / "images" / "calibration-overlay.png").stat().st_size > 1000
