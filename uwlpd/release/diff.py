"""Trial-level differences between two releases, and the semver rules they imply.

Differences come from the manifests' content digests: a trial is added, removed or changed,
and for a changed trial the arrays whose digests differ are named. Attribute differences are
named by dotted path (``variables.motion``), read from the two stores' trial attributes.

Semver rules for the content version (DESIGN.md, "Versions"): a **patch** only re-encodes
(every trial and calibration digest unchanged, none added or removed); a **minor** may add
trials and calibrations but must leave existing ones unchanged; a **major** may change or
remove anything. A release's version must be greater than its parent's.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from uwlpd.errors import VersionBumpError
from uwlpd.release.hashing import storage_errors
from uwlpd.release.manifest import RecordDigest, ReleaseManifest, semver_key
from uwlpd.release.reading import read_manifest, store_url
from uwlpd.store import layout
from uwlpd.store.backend import Backend
from uwlpd.store.dataset import open_dataset

Change = Literal["added", "removed", "changed"]
Bump = Literal["major", "minor", "patch"]
AttrsLoader = Callable[[str], Mapping[str, Any]]


@dataclass
class RecordChange:
    """How one trial (or calibration) differs between two releases.

    Attributes:
        arrays: array name -> ``added``, ``removed`` or ``changed``.
        attributes: dotted attribute path -> ``added``, ``removed`` or ``changed``.
    """

    arrays: dict[str, Change] = field(default_factory=dict)
    attributes: dict[str, Change] = field(default_factory=dict)


@dataclass
class ReleaseDiff:
    """Differences from release ``a`` to release ``b``."""

    a_version: str
    b_version: str
    added: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    changed: dict[str, RecordChange] = field(default_factory=dict)
    unchanged: int = 0
    calibrations_added: list[str] = field(default_factory=list)
    calibrations_removed: list[str] = field(default_factory=list)
    calibrations_changed: dict[str, RecordChange] = field(default_factory=dict)

    @property
    def same_content(self) -> bool:
        """Whether both releases hold the same trials and calibrations, value for value."""
        return not (self.added or self.removed or self.changed or self.calibrations_added
                    or self.calibrations_removed or self.calibrations_changed)

    def lines(self) -> list[str]:
        """A readable report, one line per trial."""
        out = [f"{self.a_version} -> {self.b_version}: {len(self.added)} added, {len(self.removed)} "
               f"removed, {len(self.changed)} changed, {self.unchanged} unchanged trials"]
        out += [f"+ {t}" for t in self.added] + [f"- {t}" for t in self.removed]
        out += [f"~ {t}: {describe_change(c)}" for t, c in sorted(self.changed.items())]
        out += [f"+ calibration {c}" for c in self.calibrations_added]
        out += [f"- calibration {c}" for c in self.calibrations_removed]
        out += [f"~ calibration {c}: {describe_change(ch)}"
                for c, ch in sorted(self.calibrations_changed.items())]
        return out


def describe_change(change: RecordChange) -> str:
    """``arrays labels/liquid; attributes variables.motion`` (with added/removed marked)."""
    def part(kind: str, items: Mapping[str, Change]) -> str:
        names = [n if c == "changed" else f"{n} ({c})" for n, c in sorted(items.items())]
        return f"{kind} {', '.join(names)}"

    parts = [part("arrays", change.arrays)] if change.arrays else []
    parts += [part("attributes", change.attributes)] if change.attributes else []
    return "; ".join(parts) or "content changed"


def compare_records(
    a: Mapping[str, RecordDigest], b: Mapping[str, RecordDigest],
    attrs_a: AttrsLoader | None = None, attrs_b: AttrsLoader | None = None,
) -> tuple[list[str], list[str], dict[str, RecordChange]]:
    """Added, removed and changed record ids from ``a`` to ``b``.

    ``attrs_a``/``attrs_b`` load a record's attributes by id; without them a changed attribute
    set is reported as the single path ``*``.
    """
    added = sorted(set(b) - set(a))
    removed = sorted(set(a) - set(b))
    changed: dict[str, RecordChange] = {}
    for rid in sorted(set(a) & set(b)):
        old, new = a[rid], b[rid]
        if old.digest == new.digest:
            continue
        change = RecordChange(arrays=_compare_keys(old.arrays, new.arrays))
        if old.attrs != new.attrs:
            if attrs_a is not None and attrs_b is not None:
                change.attributes = attribute_changes(attrs_a(rid), attrs_b(rid))
            change.attributes = change.attributes or {"*": "changed"}
        changed[rid] = change
    return added, removed, changed


def _compare_keys(a: Mapping[str, str], b: Mapping[str, str]) -> dict[str, Change]:
    out: dict[str, Change] = {}
    for name in sorted(set(a) | set(b)):
        if name not in a:
            out[name] = "added"
        elif name not in b:
            out[name] = "removed"
        elif a[name] != b[name]:
            out[name] = "changed"
    return out


def attribute_changes(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> dict[str, Change]:
    """Dotted paths of the attributes that differ (``complete`` ignored; lists compared whole).

    >>> attribute_changes({"variables": {"motion": "high", "fill": 30}},
    ...                   {"variables": {"motion": "minimal", "fill": 30}})
    {'variables.motion': 'changed'}
    """
    out: dict[str, Change] = {}
    for key in sorted(set(a) | set(b)):
        if not prefix and key == layout.COMPLETE_ATTR:
            continue
        path = f"{prefix}{key}"
        if key not in a:
            out[path] = "added"
        elif key not in b:
            out[path] = "removed"
        elif isinstance(a[key], Mapping) and isinstance(b[key], Mapping):
            out.update(attribute_changes(a[key], b[key], f"{path}."))
        elif a[key] != b[key] or type(a[key]) is not type(b[key]):
            out[path] = "changed"
    return out


def diff_manifests(
    a: ReleaseManifest, b: ReleaseManifest, *, trial_attrs: tuple[AttrsLoader, AttrsLoader] | None = None,
    calibration_attrs: tuple[AttrsLoader, AttrsLoader] | None = None,
) -> ReleaseDiff:
    """The differences from manifest ``a`` to ``b`` (attribute paths via the loaders)."""
    ta, tb = trial_attrs or (None, None)
    ca, cb = calibration_attrs or (None, None)
    added, removed, changed = compare_records(a.trials, b.trials, ta, tb)
    c_added, c_removed, c_changed = compare_records(a.calibrations, b.calibrations, ca, cb)
    unchanged = len(set(a.trials) & set(b.trials)) - len(changed)
    return ReleaseDiff(a.version, b.version, added, removed, changed, unchanged,
                       c_added, c_removed, c_changed)


@storage_errors
def diff_releases(a: str | os.PathLike[str], b: str | os.PathLike[str], *,
                  storage_options: Mapping[str, Any] | None = None) -> ReleaseDiff:
    """Trial-level differences from release ``a`` to release ``b`` (directories or URLs).

    ``storage_options``: of the fsspec file system of a remote release (credentials,
    ``endpoint_url``), used for both; never logged.
    """
    so = dict(storage_options or {})
    ma, mb = read_manifest(a, so), read_manifest(b, so)
    with open_dataset(store_url(a, ma), storage_options=so) as da, \
            open_dataset(store_url(b, mb), storage_options=so) as db:
        return diff_stores(ma, mb, da.backend, db.backend)


def diff_stores(a: ReleaseManifest, b: ReleaseManifest, store_a: Backend, store_b: Backend) -> ReleaseDiff:
    """:func:`diff_manifests` with attribute paths read from the two opened stores."""
    def loader(store: Backend, path_of: Callable[[str], str]) -> AttrsLoader:
        return lambda rid: store.group_attrs(path_of(rid)) or {}

    return diff_manifests(
        a, b,
        trial_attrs=(loader(store_a, layout.trial_path), loader(store_b, layout.trial_path)),
        calibration_attrs=(loader(store_a, layout.calibration_path),
                           loader(store_b, layout.calibration_path)),
    )


def bump_kind(old: str, new: str) -> Bump:
    """Which part of the version ``new`` raises over ``old``.

    Equal ``MAJOR.MINOR.PATCH`` with a later pre-release (``2.0.0-rc.1`` -> ``2.0.0``) counts
    as a patch.

    Raises:
        VersionBumpError: ``new`` is not greater than ``old``.
    """
    ko, kn = semver_key(old), semver_key(new)
    if kn <= ko:
        raise VersionBumpError(f"version {new} must be greater than the parent release's {old}")
    if kn[0] != ko[0]:
        return "major"
    if kn[1] != ko[1]:
        return "minor"
    return "patch"


def check_version_bump(
    parent: ReleaseManifest, version: str, child: ReleaseManifest, diff: ReleaseDiff | None = None,
) -> Bump:
    """Enforce the semver rules of the module docstring for ``child`` following ``parent``.

    Args:
        parent: the parent release's manifest.
        version: the new release's version.
        child: the new release's manifest (its digests).
        diff: the differences from ``parent`` to ``child`` if already computed (with attribute
            paths, for the message).

    Returns:
        The kind of bump.

    Raises:
        VersionBumpError: naming the trials that need a larger bump and the version to use.
    """
    bump = bump_kind(parent.version, version)
    diff = diff or diff_manifests(parent, child)
    major, minor, _patch = (int(p) for p in parent.version.split("-")[0].split("."))
    edits = [f"trial {t} changed ({describe_change(c)})" for t, c in diff.changed.items()]
    edits += [f"trial {t} removed" for t in diff.removed]
    edits += [f"calibration {c} changed" for c in diff.calibrations_changed]
    edits += [f"calibration {c} removed" for c in diff.calibrations_removed]
    if edits and bump != "major":
        raise VersionBumpError(
            f"version {version} is a {bump} bump over {parent.version}, but existing data changed: "
            f"{'; '.join(edits)}. Changing existing trials needs a major bump ({major + 1}.0.0)"
        )
    additions = [f"trial {t}" for t in diff.added] + [f"calibration {c}" for c in diff.calibrations_added]
    if additions and bump == "patch":
        raise VersionBumpError(
            f"version {version} is a patch over {parent.version}, but it adds {', '.join(additions)}; "
            "a patch may only re-encode the same data. Adding trials needs a minor bump "
            f"({major}.{minor + 1}.0)"
        )
    return bump
