"""Dataset releases: build, verify, diff and publish versioned, checksummed releases.

A release is a directory (or object-store prefix) holding the dataset store, a dataset card,
a Croissant description, ``manifest.json`` and optionally its signature ``manifest.json.sig``;
see ``docs/releases.md``.
"""

from uwlpd.release.build import build_release
from uwlpd.release.diff import RecordChange, ReleaseDiff, check_version_bump, diff_manifests, diff_releases
from uwlpd.release.manifest import ReleaseManifest, Split
from uwlpd.release.publish import publish_release
from uwlpd.release.reading import read_manifest, store_url
from uwlpd.release.signing import generate_keypair, sign_release
from uwlpd.release.splits import release_splits, split_trial_ids
from uwlpd.release.verify import VerifyReport, verify_release

__all__ = [
    "RecordChange", "ReleaseDiff", "ReleaseManifest", "Split", "VerifyReport", "build_release",
    "check_version_bump", "diff_manifests", "diff_releases", "generate_keypair", "publish_release",
    "read_manifest", "release_splits", "sign_release", "split_trial_ids", "store_url", "verify_release",
]
