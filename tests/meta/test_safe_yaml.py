"""trial.yaml limits: size, nesting, string and number lengths, duplicate keys, aliases."""

from __future__ import annotations

from pathlib import Path

import pytest

from uwlpd.errors import MetadataError
from uwlpd.meta.safe_yaml import MAX_DEPTH, MAX_NUMBER_CHARS, MAX_STRING_CHARS, MAX_YAML_BYTES, load_yaml
from uwlpd.recordings.base import read_sidecar


def test_plain_metadata_loads_as_before() -> None:
    text = b"trial_id: t1\nvariables: {arm: left, fill: 90}\ncolor_camera:\n  width: 320\n  distortion: [0.1, -2]\n"
    assert load_yaml(text, "trial.yaml") == {"trial_id": "t1", "variables": {"arm": "left", "fill": 90},
                                             "color_camera": {"width": 320, "distortion": [0.1, -2]}}


@pytest.mark.parametrize(("text", "message"), [
    (b"trial_id: t\nonset_frame: " + b"9" * 5000 + b"\n",
     r"^trial\.yaml line 2, onset_frame: a number of 5000 characters; at most 32 are read$"),
    (b"near_m: 0." + b"1" * 40 + b"\n", r"line 1, near_m: a number of 42 characters"),
    (b"a: " + b"[" * 5000 + b"]" * 5000 + b"\n", r"line 1, a\.\[0\]\.\[0\]\.<\d+ levels>\.\[0\]\.\[0\]: nested more "
                                                 r"than 32 levels deep"),
    (b"description: " + b"x" * 70_000 + b"\n", r"line 1, description: a string of 70,000 characters; at most 65,536"),
    (b"trial_id: t\nvariables:\n  arm: left\n  fill: 90\n  arm: right\n",
     r"^trial\.yaml line 5: duplicate key 'arm' \(first at line 3\); a key may appear once$"),
    (b"trial_id: a\ntrial_id: b\n", r"line 2: duplicate key 'trial_id' \(first at line 1\)"),
    (b"{1: a, 1.0: b}\n", r"duplicate key 1\.0"),
    (b"v: &x [1, 2]\nw: *x\n", r"line 1, v: anchors and aliases"),
    (b"created: 2024-13-45\n", r"a value that cannot be read \(month must be in 1\.\.12\)"),
    (b"a: [1, 2\n", r"not valid YAML"),
    (b"d: \xff\xfe\n", r"not UTF-8 text \(byte 3\)"),
    (b"x: !!python/object:os.system ls\n", r"not valid YAML"),
])
def test_hostile_yaml_is_a_metadata_error_naming_the_place(text: bytes, message: str) -> None:
    with pytest.raises(MetadataError, match=message):
        load_yaml(text, "trial.yaml")


def test_the_limits_themselves_are_accepted() -> None:
    nested = "a: " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)
    assert load_yaml(nested.encode(), "t") is not None
    assert load_yaml(b"n: " + b"1" * MAX_NUMBER_CHARS, "t") == {"n": int("1" * MAX_NUMBER_CHARS)}
    assert load_yaml(b"d: " + b"x" * MAX_STRING_CHARS, "t") == {"d": "x" * MAX_STRING_CHARS}
    assert load_yaml(b"width: 100000000000000000000", "t") == {"width": 10**20}  # checked against the images


def test_a_file_over_the_size_limit(tmp_path: Path) -> None:
    (tmp_path / "run.mcap").write_bytes(b"")
    (tmp_path / "trial.yaml").write_bytes(b"#" * (MAX_YAML_BYTES + 10))
    with pytest.raises(MetadataError, match=r"trial\.yaml: larger than 1,048,576 bytes, the limit for a metadata file"):
        read_sidecar(str(tmp_path / "run.mcap"))


def test_read_sidecar_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "run.mcap").write_bytes(b"")
    (tmp_path / "run.yaml").write_text("trial_id: a\nfill: 1\nfill: 2\n")
    with pytest.raises(MetadataError, match=r"run\.yaml line 3: duplicate key 'fill'"):
        read_sidecar(str(tmp_path / "run.mcap"))
