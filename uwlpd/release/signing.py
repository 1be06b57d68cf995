"""Signing releases: an ed25519 signature over the bytes of ``manifest.json``, kept beside it.

The manifest holds the sha256 of every file and the content digest of every trial, so a valid
signature over its bytes, together with ``release verify`` (which re-hashes the files and
recomputes the digests), vouches for the whole release: an edit to the manifest breaks the
signature, an edit to the data breaks a hash or a digest.

Keys are PEM files (``uwlpd release keygen``): the private key as unencrypted PKCS#8, written
with mode 0600, and the public key as SubjectPublicKeyInfo (an OpenSSH ``ssh-ed25519`` line is
read too). The signature file ``manifest.json.sig`` is JSON::

    {"algorithm": "ed25519", "key_id": "<sha256 of the raw public key, 16 hex>",
     "manifest_sha256": "<sha256 of manifest.json>", "signature": "<base64, 64 bytes>"}

Needs the ``cryptography`` package: ``pip install 'uwlpd[sign]'``.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

from uwlpd.errors import ReleaseExistsError, SignatureError, require
from uwlpd.progress import Progress
from uwlpd.release.manifest import MANIFEST_NAME, SIGNATURE_NAME, manifest_digest, parse_manifest
from uwlpd.release.staging import write_atomic

if TYPE_CHECKING:
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

ALGORITHM = "ed25519"
PUBLIC_SUFFIX = ".pub"
"""``keygen OUT`` writes the private key to ``OUT`` and the public key to ``OUT.pub``."""


def _require() -> None:
    require("cryptography", "sign")


def key_id(public: Ed25519PublicKey) -> str:
    """A short name of a public key: the first 16 hex digits of the sha256 of its raw bytes."""
    from cryptography.hazmat.primitives import serialization

    raw = public.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return hashlib.sha256(raw).hexdigest()[:16]


def generate_keypair(output: str | os.PathLike[str]) -> tuple[Path, Path, str]:
    """Make a new ed25519 key pair: the private key at ``output``, the public key at ``output.pub``.

    Returns:
        ``(private_path, public_path, key_id)``.

    Raises:
        ReleaseExistsError: either file exists (a key is never overwritten).
    """
    _require()
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    private_path = Path(output)
    public_path = private_path.with_name(private_path.name + PUBLIC_SUFFIX)
    for path in (private_path, public_path):
        if os.path.lexists(path):
            raise ReleaseExistsError(f"{path} already exists; keys are never overwritten, choose a new name")
    key = Ed25519PrivateKey.generate()
    private_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                    serialization.NoEncryption())
    public_pem = key.public_key().public_bytes(serialization.Encoding.PEM,
                                               serialization.PublicFormat.SubjectPublicKeyInfo)
    private_path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(private_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(private_pem)
    write_atomic(public_path, public_pem)
    return private_path, public_path, key_id(key.public_key())


def load_private_key(path: str | os.PathLike[str]) -> Ed25519PrivateKey:
    """Read an unencrypted PEM (PKCS#8) ed25519 private key.

    Raises:
        SignatureError: the file is missing, not a PEM private key, encrypted or not ed25519.
    """
    _require()
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    data = _read_key_file(path, "private key")
    try:
        key: object = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as exc:
        raise SignatureError(f"{path} is not an unencrypted PEM private key: {exc}") from None
    if not isinstance(key, Ed25519PrivateKey):
        raise SignatureError(f"{path} is a {type(key).__name__}, not an ed25519 key (uwlpd release keygen)")
    return key


def load_public_key(path: str | os.PathLike[str]) -> Ed25519PublicKey:
    """Read an ed25519 public key (PEM SubjectPublicKeyInfo or an OpenSSH ``ssh-ed25519`` line).

    Raises:
        SignatureError: the file is missing, not a public key, or not ed25519.
    """
    _require()
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

    data = _read_key_file(path, "public key")
    key: object
    try:
        if data.lstrip().startswith(b"ssh-"):
            key = serialization.load_ssh_public_key(data.strip())
        else:
            key = serialization.load_pem_public_key(data)
    except (ValueError, TypeError, binascii.Error) as exc:
        raise SignatureError(f"{path} is not a PEM or OpenSSH public key: {exc}") from None
    if not isinstance(key, Ed25519PublicKey):
        raise SignatureError(f"{path} is a {type(key).__name__}, not an ed25519 public key")
    return key


def _read_key_file(path: str | os.PathLike[str], what: str) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(1 << 16)
    except OSError as exc:
        raise SignatureError(f"cannot read the {what} {path}: {exc.strerror or exc}") from None


def signature_bytes(manifest: bytes, key: Ed25519PrivateKey) -> bytes:
    """The content of ``manifest.json.sig`` for the manifest bytes ``manifest``."""
    record = {
        "algorithm": ALGORITHM, "key_id": key_id(key.public_key()), "manifest_sha256": manifest_digest(manifest),
        "signature": base64.b64encode(key.sign(manifest)).decode(),
    }
    return (json.dumps(record, indent=1, sort_keys=True) + "\n").encode()


def sign_release(release: str | os.PathLike[str], key: str | os.PathLike[str], *, workers: int | None = None,
                 progress: Progress | None = None) -> tuple[Path, str]:
    """Sign a local release: verify it in full, then write ``manifest.json.sig`` beside its manifest.

    ``progress`` gets the verification's events (:func:`~uwlpd.release.verify.verify_release`).

    Returns:
        ``(signature_path, key_id)``.

    Raises:
        SignatureError: a bad key. ReleaseExistsError: the release is already signed.
        ReleaseVerifyError, IncompleteReleaseError: the release does not match its manifest.
    """
    from uwlpd.release.verify import verify_release

    private = load_private_key(key)
    root = Path(release)
    target = root / SIGNATURE_NAME
    if os.path.lexists(target):
        raise ReleaseExistsError(f"{target} exists: the release is already signed; delete it to sign again")
    verify_release(root, workers=workers, progress=progress).raise_for_problems()
    data = (root / MANIFEST_NAME).read_bytes()
    parse_manifest(data, str(root / MANIFEST_NAME))
    write_atomic(target, signature_bytes(data, private))
    return target, key_id(private.public_key())


def check_signature(manifest: bytes, signature: bytes | None, public: Ed25519PublicKey) -> str | None:
    """Why ``signature`` (the bytes of ``manifest.json.sig``, ``None`` when absent) does not sign
    ``manifest`` with ``public``; ``None`` when it does."""
    from cryptography.exceptions import InvalidSignature

    wanted = key_id(public)
    if signature is None:
        return f"the release is not signed (no {SIGNATURE_NAME}), so it cannot be checked against key {wanted}"
    try:
        record = json.loads(signature)
        algorithm, signer, sha = record["algorithm"], record["key_id"], record["manifest_sha256"]
        raw = base64.b64decode(record["signature"], validate=True)
    except (ValueError, KeyError, TypeError, RecursionError, binascii.Error):
        return f"{SIGNATURE_NAME} is not a uwlpd signature file"
    if algorithm != ALGORITHM:
        return f"{SIGNATURE_NAME} uses {str(algorithm)[:20]!r}, not {ALGORITHM}"
    if signer != wanted:
        return f"signed with key {str(signer)[:32]}, not with the given public key {wanted}"
    if sha != manifest_digest(manifest):
        return f"{MANIFEST_NAME} changed after it was signed (its sha256 differs from the signed one)"
    try:
        public.verify(raw, manifest)
    except InvalidSignature:
        return f"the signature does not match {MANIFEST_NAME} and public key {wanted}"
    return None
