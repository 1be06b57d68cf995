"""``croissant.json``: Croissant 1.0 with the trial record set, checksums and RAI fields."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


def _doc(release: Path) -> dict:
    return json.loads((release / "croissant.json").read_text())


def test_structure_and_checksums(release: Path) -> None:
    doc = _doc(release)
    assert doc["conformsTo"] == "http://mlcommons.org/croissant/1.0" and doc["version"] == "1.0.0"
    files = {d["@id"]: d for d in doc["distribution"]}
    table = files["trials.csv"]
    assert table["sha256"] == hashlib.sha256((release / "trials.csv").read_bytes()).hexdigest()
    assert files["store-files"]["includes"] == "dataset.zarr/**"
    trials = next(r for r in doc["recordSet"] if r["@id"] == "trials")
    fields = {f["name"]: f["dataType"] for f in trials["field"]}
    assert fields["trial_id"] == "sc:Text" and fields["fill"] == "sc:Integer"
    splits = next(r for r in doc["recordSet"] if r["@id"] == "splits")
    assert {row["splits/name"] for row in splits["data"]} == {"test", "train"}


def test_rai_fields(release: Path) -> None:
    doc = _doc(release)
    assert "thermal camera" in doc["rai:dataCollection"]
    assert "threshold" in doc["rai:dataAnnotationProtocol"][0]
    assert any("threshold = 0.6" in p and "onset_c = 35.0" in p for p in doc["rai:dataPreprocessingProtocol"])
    assert any("register" in t for t in doc["rai:machineAnnotationTools"])
    assert doc["rai:dataLimitations"]


def test_mlcroissant_validate(release: Path) -> None:
    pytest.importorskip("mlcroissant")
    beside_python = str(Path(sys.executable).parent)
    command = shutil.which("mlcroissant", path=beside_python) or shutil.which("mlcroissant")
    assert command, "mlcroissant is installed but its command is not on PATH"
    result = subprocess.run([command, "validate", "--jsonld", str(release / "croissant.json")],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Done." in result.stderr and "error" not in result.stderr.lower()


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_mlcroissant_reads_the_trials(release: Path) -> None:
    mlc = pytest.importorskip("mlcroissant")
    dataset = mlc.Dataset(str(release / "croissant.json"))
    ids = sorted(r["trials/trial_id"].decode() for r in dataset.records("trials"))
    assert ids == ["r0", "r1", "r2", "s0"]
