"""Signed releases: keygen, sign, verify with the public key; any edit to manifest or data fails."""

from __future__ import annotations

import base64
import json
import random
import stat
from pathlib import Path

import pytest
from click.testing import CliRunner

from uwlpd.cli.main import cli
from uwlpd.errors import ReleaseExistsError, ReleaseVerifyError, SignatureError
from uwlpd.release import generate_keypair, publish_release, sign_release, verify_release
from uwlpd.release.digest import group_digest
from uwlpd.release.hashing import FileTree, hash_files
from uwlpd.release.manifest import MANIFEST_NAME, SIGNATURE_NAME, manifest_bytes, manifest_digest, parse_manifest
from uwlpd.release.signing import check_signature, key_id, load_public_key
from uwlpd.store.dataset import open_dataset
from uwlpd.store.layout import trial_path

pytest.importorskip("cryptography", reason="signing needs the sign extra: pip install 'uwlpd[sign]'")


@pytest.fixture
def keys(tmp_path: Path) -> tuple[Path, Path]:
    private, public, _ = generate_keypair(tmp_path / "keys" / "release")
    return private, public


@pytest.fixture
def signed(release: Path, keys: tuple[Path, Path]) -> Path:
    sign_release(release, keys[0])
    return release


def test_keygen_files(tmp_path: Path) -> None:
    private, public, kid = generate_keypair(tmp_path / "k")
    assert (private, public) == (tmp_path / "k", tmp_path / "k.pub")
    assert stat.S_IMODE(private.stat().st_mode) == 0o600
    assert private.read_text().startswith("-----BEGIN PRIVATE KEY-----")
    assert public.read_text().startswith("-----BEGIN PUBLIC KEY-----")
    assert len(kid) == 16 and key_id(load_public_key(public)) == kid
    with pytest.raises(ReleaseExistsError, match="never overwritten"):
        generate_keypair(tmp_path / "k")


def test_signed_release_verifies(signed: Path, keys: tuple[Path, Path]) -> None:
    record = json.loads((signed / SIGNATURE_NAME).read_text())
    assert record["algorithm"] == "ed25519" and record["key_id"] == key_id(load_public_key(keys[1]))
    report = verify_release(signed, public_key=keys[1])
    assert report.ok and report.signature_key == record["key_id"] and report.signature_error is None
    assert report.digests_checked == 4 and report.extra == []  # the signature is not an extra file
    assert verify_release(signed).ok  # without a key the signature is not checked


def test_every_one_byte_edit_of_the_manifest_breaks_the_signature(signed: Path, keys: tuple[Path, Path]) -> None:
    data = (signed / MANIFEST_NAME).read_bytes()
    signature = (signed / SIGNATURE_NAME).read_bytes()
    public = load_public_key(keys[1])
    assert check_signature(data, signature, public) is None
    for position in range(len(data)):
        edited = bytearray(data)
        edited[position] ^= 0x01
        assert check_signature(bytes(edited), signature, public) is not None, position


@pytest.mark.parametrize("seed", range(4))
def test_one_byte_edit_of_the_manifest_fails_verify(signed: Path, keys: tuple[Path, Path], seed: int) -> None:
    data = bytearray((signed / MANIFEST_NAME).read_bytes())
    position = random.Random(seed).randrange(len(data))
    data[position] ^= 0x20
    (signed / MANIFEST_NAME).write_bytes(bytes(data))
    report = verify_release(signed, public_key=keys[1])
    assert not report.ok
    assert report.problems() == [f"signature: {MANIFEST_NAME} changed after it was signed (its sha256 differs "
                                 "from the signed one)"]


def test_one_byte_edit_of_any_data_file_fails(signed: Path, keys: tuple[Path, Path]) -> None:
    files = sorted(parse_manifest((signed / MANIFEST_NAME).read_bytes(), "m").files)
    rng = random.Random(11)
    for relpath in files:
        path = signed / relpath
        original = path.read_bytes()
        edited = bytearray(original)
        edited[rng.randrange(len(edited))] ^= 0x01
        path.write_bytes(bytes(edited))
        report = verify_release(signed, public_key=keys[1])
        assert report.changed == {relpath: "sha256 differs from the manifest"}, relpath
        assert not report.ok and report.signature_error is None
        path.write_bytes(original)
    assert verify_release(signed, public_key=keys[1]).ok


def _reissue_manifest(release: Path) -> None:
    """Edit trial r1's description and rewrite the manifest to match (hashes and digests)."""
    group = release / "dataset.zarr" / "trials" / "r1" / "zarr.json"
    record = json.loads(group.read_text())
    record["attributes"]["description"] = "edited after release"
    group.write_text(json.dumps(record))
    manifest = parse_manifest((release / MANIFEST_NAME).read_bytes(), "m")
    with open_dataset(release / "dataset.zarr") as ds:
        trials = dict(manifest.trials, r1=group_digest(ds.backend, trial_path("r1")))
    assert trials["r1"] != manifest.trials["r1"]
    tree = FileTree.at(release)
    sizes = {p: s for p, s in tree.sizes().items() if p not in (MANIFEST_NAME, SIGNATURE_NAME)}
    files = hash_files(tree, sizes)
    forged = manifest.model_copy(update={"files": files, "trials": trials})
    (release / MANIFEST_NAME).write_bytes(manifest_bytes(forged))


def test_consistent_edit_fails_only_with_the_key(signed: Path, keys: tuple[Path, Path]) -> None:
    _reissue_manifest(signed)
    assert verify_release(signed).ok  # hashes and digests all match the new manifest
    report = verify_release(signed, public_key=keys[1])
    assert not report.ok and "changed after it was signed" in str(report.signature_error)
    record = json.loads((signed / SIGNATURE_NAME).read_text())
    record["manifest_sha256"] = manifest_digest((signed / MANIFEST_NAME).read_bytes())  # forged to match
    (signed / SIGNATURE_NAME).write_text(json.dumps(record))
    report = verify_release(signed, public_key=keys[1])
    assert str(report.signature_error).startswith(f"the signature does not match {MANIFEST_NAME}")


def test_unsigned_release_fails_with_a_key(release: Path, keys: tuple[Path, Path]) -> None:
    report = verify_release(release, public_key=keys[1])
    assert not report.ok and report.checked == 0
    assert report.problems() == [f"signature: the release is not signed (no {SIGNATURE_NAME}), so it cannot be "
                                 f"checked against key {key_id(load_public_key(keys[1]))}"]


def test_wrong_key_and_forged_signature(tmp_path: Path, signed: Path, keys: tuple[Path, Path]) -> None:
    _, other, other_id = generate_keypair(tmp_path / "other")
    report = verify_release(signed, public_key=other)
    assert f"not with the given public key {other_id}" in str(report.signature_error)
    record = json.loads((signed / SIGNATURE_NAME).read_text())
    raw = bytearray(base64.b64decode(record["signature"]))
    raw[5] ^= 0x01
    record["signature"] = base64.b64encode(bytes(raw)).decode()
    (signed / SIGNATURE_NAME).write_text(json.dumps(record))
    report = verify_release(signed, public_key=keys[1])
    assert report.signature_error == (f"the signature does not match {MANIFEST_NAME} and public key "
                                      f"{key_id(load_public_key(keys[1]))}")
    (signed / SIGNATURE_NAME).write_text("not json")
    assert verify_release(signed, public_key=keys[1]).signature_error == (
        f"{SIGNATURE_NAME} is not a uwlpd signature file")


def test_sign_refuses_a_damaged_or_signed_release(release: Path, keys: tuple[Path, Path]) -> None:
    original = (release / "trials.csv").read_bytes()
    (release / "trials.csv").write_text("tampered")
    with pytest.raises(ReleaseVerifyError, match=r"changed: trials\.csv"):
        sign_release(release, keys[0])
    assert not (release / SIGNATURE_NAME).exists()
    (release / "trials.csv").write_bytes(original)
    sign_release(release, keys[0])
    with pytest.raises(ReleaseExistsError, match="already signed"):
        sign_release(release, keys[0])


def test_bad_key_files(tmp_path: Path, release: Path, keys: tuple[Path, Path]) -> None:
    with pytest.raises(SignatureError, match="not an unencrypted PEM private key"):
        sign_release(release, keys[1])
    with pytest.raises(SignatureError, match="not a PEM or OpenSSH public key"):
        verify_release(release, public_key=keys[0])
    with pytest.raises(SignatureError, match="cannot read the public key"):
        verify_release(release, public_key=tmp_path / "nope.pub")


def test_signed_release_publishes_with_its_signature(signed: Path, keys: tuple[Path, Path]) -> None:
    url = "memory://uwlpd-signed/1.0.0"
    publish_release(signed, url)
    report = verify_release(url, public_key=keys[1])
    assert report.ok and report.signature_key is not None and report.digests_checked == 4


def test_cli_keygen_sign_verify(tmp_path: Path, release: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(cli, ["release", "keygen", str(tmp_path / "k")])
    assert result.exit_code == 0 and "private key" in result.stdout
    result = runner.invoke(cli, ["release", "verify", str(release), "--public-key", str(tmp_path / "k.pub")])
    assert result.exit_code == 1 and "the release is not signed" in result.stderr
    assert "Traceback" not in result.stderr
    result = runner.invoke(cli, ["release", "sign", str(release), "--key", str(tmp_path / "k")])
    assert result.exit_code == 0 and SIGNATURE_NAME in result.stdout
    result = runner.invoke(cli, ["release", "verify", str(release), "--public-key", str(tmp_path / "k.pub")])
    assert result.exit_code == 0 and "signature valid" in result.stdout and "4 trial and calibration" in result.stdout
    (release / "README.md").write_text("edited")
    result = runner.invoke(cli, ["release", "verify", str(release), "--public-key", str(tmp_path / "k.pub")])
    assert result.exit_code == 1 and "changed: README.md" in result.stderr
