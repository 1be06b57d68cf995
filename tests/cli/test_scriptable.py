"""The CLI for scripts: --json outputs with their documented shapes, -q/-v logging, no progress bars
in redirected output, and convert --overwrite that replaces the old dataset only when the new one is whole."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import zarr
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.release import build_release

from ..conftest import make_robot, tree_digest

REPO = Path(__file__).resolve().parents[2]


def run(*args: str) -> Any:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


def test_info_json(ds: Path) -> None:
    result = run("info", str(ds), "--json")
    assert result.exit_code == 0
    got = json.loads(result.stdout)
    assert set(got) == {"name", "version", "description", "license", "url", "format", "format_version", "trials",
                        "calibrations", "trial_ids", "calibration_ids", "counts", "color_codec"}
    assert got["color_codec"] == "lossless"
    assert (got["name"], got["version"], got["format"], got["url"]) == ("test", "1.2.3", "zarr", str(ds))
    assert got["format_version"] == uwlpd.FORMAT_VERSION == "1.4"
    assert got["trials"] == 3 and got["trial_ids"] == ["r0", "r1", "s0"] and got["calibrations"] == 0
    assert got["counts"]["robot"]["source"] == {"cup": 1, "mug": 1}
    assert got["counts"]["robot"]["fill"] == {"60": 1, "90": 1}  # JSON keys are strings
    assert sum(got["counts"]["sim"]["fill"].values()) == 1


def test_validate_json(ds: Path) -> None:
    result = run("validate", str(ds), "--json")
    assert result.exit_code == 0
    got = json.loads(result.stdout)
    assert got == {"dataset": str(ds), "valid": True, "deep": False, "trials": 3, "calibrations": 0,
                   "unrecorded": 0, "problems": [], "warnings": []}
    del zarr.open_group(ds, mode="r+")["trials/r1/depth"]
    result = run("validate", str(ds), "--json", "--deep")
    assert result.exit_code == 1
    got = json.loads(result.stdout)
    assert got["valid"] is False and got["deep"] is True and len(got["problems"]) == 3
    assert any("'depth' were committed but are missing" in p for p in got["problems"])


def test_query_json_flag(ds: Path) -> None:
    result = run("query", str(ds), 'domain == "robot"', "--json")
    rows = json.loads(result.stdout)
    assert [r["trial_id"] for r in rows] == ["r0", "r1"] and [r["fill"] for r in rows] == [60, 90]
    assert run("query", str(ds), 'domain == "robot"', "--format", "json").stdout == result.stdout


@pytest.fixture
def release(tmp_path: Path, ds: Path) -> Path:
    out = tmp_path / "v1.0.0"
    build_release(ds, out, "1.0.0", splits={"test": 'source == "mug"'})
    return out


def test_release_verify_json(release: Path) -> None:
    result = run("release", "verify", str(release), "--json")
    assert result.exit_code == 0
    got = json.loads(result.stdout)
    assert got["ok"] is True and got["problems"] == [] and got["version"] == "1.0.0"
    files = [p for p in tree_digest(release) if p != "manifest.json"]
    assert got["checked"] == len(files) and got["digests_checked"] == 3  # 3 trials, no calibrations
    assert got["missing"] == [] and got["changed"] == {} and got["signature_key"] is None
    victim = sorted(p for p in files if "/trials/r0/" in p and p.endswith("zarr.json"))[0]
    (release / victim).write_text("{}")
    result = run("release", "verify", str(release), "--json")
    assert result.exit_code == 1
    got = json.loads(result.stdout)
    assert got["ok"] is False and victim in got["changed"] and got["problems"][0].startswith(f"changed: {victim}")


def test_release_diff_json(tmp_path: Path, ds: Path, release: Path) -> None:
    with uwlpd.DatasetWriter.open(ds) as w:
        w.add_trial(*make_robot("r2", seed=2))
    v2 = tmp_path / "v1.1.0"
    build_release(ds, v2, "1.1.0", parent=release)
    got = json.loads(run("release", "diff", str(release), str(v2), "--json").stdout)
    assert (got["a_version"], got["b_version"]) == ("1.0.0", "1.1.0")
    assert got["added"] == ["r2"] and got["removed"] == [] and got["changed"] == {} and got["unchanged"] == 3


def test_errors_with_json_stay_on_stderr(tmp_path: Path) -> None:
    result = run("info", str(tmp_path / "missing.zarr"), "--json")
    assert result.exit_code == 1 and result.stdout == "" and result.stderr.startswith("error: no dataset at")


def test_verbose_and_quiet_set_the_log_level(ds: Path, tmp_path: Path) -> None:
    result = run("-v", "convert", str(ds), str(tmp_path / "a.h5"))
    assert result.exit_code == 0
    assert f"INFO uwlpd.store.convert: convert {ds} -> {tmp_path / 'a.h5'} (hdf5, 3 trials)" in result.stderr
    assert logging.getLogger("uwlpd").level == logging.INFO
    result = run("convert", str(ds), str(tmp_path / "b.h5"))
    assert result.exit_code == 0 and result.stderr == "" and logging.getLogger("uwlpd").level == logging.WARNING
    result = run("-vv", "convert", str(ds), str(tmp_path / "c.h5"))
    assert logging.getLogger("uwlpd").level == logging.DEBUG and "INFO uwlpd.store.convert" in result.stderr
    result = run("-q", "validate", str(tmp_path / "c.h5"))
    assert result.exit_code == 0 and result.stderr == "" and logging.getLogger("uwlpd").level == logging.ERROR


def test_library_logs_nothing_unless_asked(ds: Path, tmp_path: Path) -> None:
    code = ("import logging, uwlpd.store.convert as c; logging.getLogger('uwlpd').setLevel(logging.DEBUG); "
            f"c.convert_dataset({str(ds)!r}, {str(tmp_path / 'x.h5')!r})")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert done.stdout == "" and done.stderr == ""
    code = ("import logging; logging.basicConfig(level=logging.INFO); import uwlpd.store.convert as c; "
            f"c.convert_dataset({str(ds)!r}, {str(tmp_path / 'y.h5')!r})")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert "INFO:uwlpd.store.convert:convert" in done.stderr


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


BAR_MARKS = ("it/s", "trial/s", "s/trial", "%|", "\r")


def test_no_progress_bar_in_redirected_stderr(tmp_path: Path) -> None:
    """synth robot with 2 trials, stderr to a file (not a terminal): no tqdm text at all."""
    err_path = tmp_path / "err.txt"
    with err_path.open("w") as err:
        done = subprocess.run(
            [sys.executable, "-m", "uwlpd.cli", "synth", "robot", str(tmp_path / "raw"), "--trials", "2",
             "--frames", "6", "--scale", "0.25"],
            stdout=subprocess.PIPE, stderr=err, text=True, env=_env(), timeout=300,
        )
    assert done.returncode == 0, err_path.read_text()
    stderr = err_path.read_text()
    assert not any(mark in stderr for mark in BAR_MARKS), stderr
    assert len(list((tmp_path / "raw").iterdir())) == 2  # the work was done


def test_progress_bar_on_a_terminal(monkeypatch: pytest.MonkeyPatch, ds: Path, tmp_path: Path) -> None:
    """The same bar is drawn when stderr is a terminal, and -q hides it."""
    from uwlpd.cli import common

    class Tty:
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(common.sys, "stderr", Tty())
    common.configure_logging(0, False)
    assert common.show_progress()
    common.configure_logging(0, True)
    assert not common.show_progress()
    common.configure_logging(0, False)


def test_convert_overwrite_replaces_a_dataset(ds: Path, tmp_path: Path, info: DatasetInfo) -> None:
    dest = tmp_path / "dest.zarr"
    with uwlpd.create_dataset(dest, info) as w:
        w.add_trial(*make_robot("old", seed=5))
    result = run("convert", str(ds), str(dest))
    assert result.exit_code == 1 and "pass --overwrite to replace it" in result.stderr
    assert "overwrite=" not in result.stderr
    with uwlpd.open_dataset(dest) as d:
        assert d.trial_ids == ["old"]
    result = run("convert", str(ds), str(dest), "--overwrite")
    assert result.exit_code == 0, result.output
    with uwlpd.open_dataset(dest) as d, uwlpd.open_dataset(ds) as s:
        assert d.trial_ids == ["r0", "r1", "s0"]
        assert (d.trials["r1"].depth[:] == s.trials["r1"].depth[:]).all()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".dest")] == []
    assert run("validate", str(dest)).exit_code == 0


def test_convert_overwrite_hdf5(ds: Path, tmp_path: Path, info: DatasetInfo) -> None:
    dest = tmp_path / "dest.h5"
    with uwlpd.create_dataset(dest, info) as w:
        w.add_trial(*make_robot("old", seed=5))
    assert run("convert", str(ds), str(dest), "--overwrite").exit_code == 0
    with uwlpd.open_dataset(dest) as d:
        assert d.format == "hdf5" and d.trial_ids == ["r0", "r1", "s0"]


def test_convert_overwrite_failure_keeps_the_old_dataset(
    ds: Path, tmp_path: Path, info: DatasetInfo, monkeypatch: pytest.MonkeyPatch
) -> None:
    dest = tmp_path / "dest.zarr"
    with uwlpd.create_dataset(dest, info) as w:
        w.add_trial(*make_robot("old", seed=5))
    before = tree_digest(dest)
    from uwlpd.store import convert

    def broken(*args: Any, **kwargs: Any) -> int:
        raise OSError("disk full")

    monkeypatch.setattr(convert, "_copy_trials", broken)
    with pytest.raises(OSError, match="disk full"):
        convert.convert_dataset(ds, dest, overwrite=True)
    assert tree_digest(dest) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".dest")] == []


def test_convert_overwrite_never_replaces_other_things(ds: Path, tmp_path: Path) -> None:
    dest = tmp_path / "photos"
    dest.mkdir()
    (dest / "keep.jpg").write_bytes(b"\xff\xd8 my photo")
    result = run("convert", str(ds), str(dest), "--overwrite")
    assert result.exit_code == 1 and "is not a uwlpd dataset" in result.stderr and "not replaced" in result.stderr
    assert (dest / "keep.jpg").read_bytes() == b"\xff\xd8 my photo"
    result = run("convert", str(ds), str(ds.parent), "--overwrite")  # holds the source
    assert result.exit_code == 1 and "holds the source" in result.stderr and ds.is_dir()
