"""``uwlpd release build|verify|diff|publish``: output and exit codes, no tracebacks."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from uwlpd.cli.main import cli


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, ["release", *args])
    return result.exit_code, result.stdout, result.stderr


def test_build_verify_diff_publish(tmp_path: Path, dataset: Path) -> None:
    out = tmp_path / "r1"
    code, stdout, stderr = run("build", str(dataset), "--version", "1.0.0", "-o", str(out),
                               "--split", 'test=collection == "test"')
    assert code == 0, stderr
    assert "built uwlpd-test 1.0.0: 4 trials" in stdout
    code, stdout, _ = run("verify", str(out))
    assert code == 0 and "release 1.0.0 ok" in stdout
    code, stdout, _ = run("diff", str(out), str(out))
    assert code == 0 and "0 added, 0 removed, 0 changed, 4 unchanged" in stdout
    code, stdout, _ = run("diff", "--json", str(out), str(out))
    assert json.loads(stdout)["unchanged"] == 4
    code, stdout, stderr = run("publish", str(out), str(tmp_path / "pub"))
    assert code == 0, stderr
    assert "published release 1.0.0" in stdout and (tmp_path / "pub/manifest.json").is_file()


def test_verify_names_the_file_and_exits_1(release: Path) -> None:
    (release / "trials.csv").write_text("tampered")
    code, _, stderr = run("verify", str(release))
    assert code == 1
    assert "changed: trials.csv" in stderr and "error: " in stderr and "Traceback" not in stderr


def test_incomplete_release(release: Path) -> None:
    (release / "manifest.json").unlink()
    code, _, stderr = run("verify", str(release))
    assert code == 1 and stderr.startswith("error: ") and "incomplete" in stderr


def test_errors_are_clean(tmp_path: Path, dataset: Path, release: Path) -> None:
    code, _, stderr = run("build", str(dataset), "--version", "1.0", "-o", str(tmp_path / "x"))
    assert code == 1 and "not a semver version" in stderr and "Traceback" not in stderr
    code, _, stderr = run("build", str(dataset), "--version", "1.0.0", "-o", str(tmp_path / "x"),
                          "--split", "bad")
    assert code == 1 and "NAME=EXPRESSION" in stderr
    code, _, stderr = run("build", str(dataset), "--version", "1.0.0", "-o", str(tmp_path / "y"),
                          "--parent", str(release))
    assert code == 1 and "must be greater" in stderr
    code, _, stderr = run("diff", str(release), str(tmp_path / "nowhere"))
    assert code == 1 and "no release at" in stderr
