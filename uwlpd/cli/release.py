"""Release commands: ``uwlpd release build|verify|diff|publish|keygen|sign``."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors, storage_option_flags
from uwlpd.release.build import SiteBuilder, build_release
from uwlpd.release.diff import diff_releases
from uwlpd.release.publish import publish_release
from uwlpd.release.signing import generate_keypair, sign_release
from uwlpd.release.splits import splits_from_args
from uwlpd.release.verify import verify_release
from uwlpd.viz.site import build_site


@click.group("release")
def release() -> None:
    """Build, verify, compare and publish versioned dataset releases."""


@release.command("build")
@click.argument("dataset")
@click.option("--version", "version", required=True, help="Content version of the release (semver, X.Y.Z).")
@click.option("-o", "--output", required=True, help="Release directory to create (must not exist).")
@click.option("--parent", default=None, help="Previous release (directory or URL); semver rules are checked.")
@click.option("--split", "splits", multiple=True, metavar="NAME=EXPR",
              help="A named query, e.g. test='collection == \"test\"' (repeatable; default: the parent's).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Threads for hashing (and site processes).")
@click.option("--site", "with_site", is_flag=True,
              help="Put the dataset browser (uwlpd browse) in the release as site/, linked from the card.")
@storage_option_flags("a remote --parent release")
@handle_errors
def build(dataset: str, version: str, output: str, parent: str | None, splits: tuple[str, ...],
          workers: int | None, with_site: bool, storage_options: dict[str, Any]) -> None:
    """Build release VERSION of DATASET in a new directory OUTPUT."""
    chosen = splits_from_args(splits) if splits else None
    with ProgressBars() as bars:
        site = _site_builder(workers or 1, bars) if with_site else None
        manifest = build_release(dataset, output, version, parent=parent, splits=chosen, workers=workers, site=site,
                                 progress=bars, storage_options=storage_options)
    size = sum(f.size for f in manifest.files.values())
    click.echo(f"built {manifest.name} {manifest.version}: {len(manifest.trials)} trials, "
               f"{len(manifest.files)} files, {size / 1e6:.1f} MB -> {output}")
    from uwlpd.release.array_bytes import bytes_per_kind, describe_bytes
    from uwlpd.store.dataset import open_dataset

    with open_dataset(dataset) as ds:
        codec = str(ds.color_codec)
    for line in describe_bytes(bytes_per_kind(output, manifest), codec):
        click.echo(line)


@release.command("verify")
@click.argument("release_dir", metavar="RELEASE")
@click.option("--public-key", default=None, metavar="PUB",
              help="Also check the release's signature with this ed25519 public key (uwlpd release keygen).")
@click.option("--no-digests", is_flag=True, help="Check file hashes only; do not recompute trial digests.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Threads for hashing.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the report as a JSON object (docs/cli.md); the exit code is the same.")
@storage_option_flags("a remote RELEASE")
@handle_errors
def verify(release_dir: str, public_key: str | None, no_digests: bool, workers: int | None,
           as_json: bool, storage_options: dict[str, Any]) -> None:
    """Check RELEASE against its manifest (signature, files, trial digests); exit 1 naming what differs."""
    with ProgressBars() as bars:
        report = verify_release(release_dir, workers=workers, storage_options=storage_options,
                                digests=not no_digests, public_key=public_key, progress=bars)
    if as_json:
        click.echo(json.dumps({**asdict(report), "ok": report.ok, "problems": report.problems()}, indent=2,
                              sort_keys=True))
        if not report.ok:
            click.get_current_context().exit(1)
        return
    if report.incomplete or report.signature_error:
        raise UserError(report.problems()[0])
    for line in report.problems():
        click.echo(line, err=True)
    if not report.ok:
        raise UserError(f"{release_dir} does not match its manifest: {len(report.problems())} problem(s)")
    digests = (f"{report.digests_checked} trial and calibration digests recomputed" if report.digests_skipped is None
               else f"digests not recomputed: {report.digests_skipped}")
    signed = f", signature valid (key {report.signature_key})" if report.signature_key else ""
    click.echo(f"{release_dir}: release {report.version} ok, {report.checked} files verified, {digests}{signed}")


@release.command("keygen")
@click.argument("output", metavar="OUT")
@handle_errors
def keygen(output: str) -> None:
    """Make an ed25519 key pair: the private key OUT (mode 0600) and the public key OUT.pub."""
    private, public, key = generate_keypair(output)
    click.echo(f"key {key}: private key {private} (keep it secret), public key {public} (share it)")


@release.command("sign")
@click.argument("release_dir", metavar="RELEASE")
@click.option("--key", "key", required=True, metavar="KEY", help="The ed25519 private key (PEM).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Threads for hashing.")
@handle_errors
def sign(release_dir: str, key: str, workers: int | None) -> None:
    """Verify the local RELEASE, then sign its manifest (RELEASE/manifest.json.sig)."""
    with ProgressBars() as bars:
        path, key_name = sign_release(release_dir, key, workers=workers, progress=bars)
    click.echo(f"signed {release_dir} with key {key_name}: {path}")


@release.command("diff")
@click.argument("a")
@click.argument("b")
@click.option("--json", "as_json", is_flag=True, help="Print the differences as JSON.")
@storage_option_flags("remote releases A and B")
@handle_errors
def diff(a: str, b: str, as_json: bool, storage_options: dict[str, Any]) -> None:
    """Show the trials added, removed and changed from release A to release B."""
    result = diff_releases(a, b, storage_options=storage_options)
    if as_json:
        click.echo(json.dumps(asdict(result), indent=2, sort_keys=True))
    else:
        click.echo("\n".join(result.lines()))


@release.command("publish")
@click.argument("release_dir", metavar="RELEASE")
@click.argument("url")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Parallel uploads.")
@storage_option_flags("URL")
@handle_errors
def publish(release_dir: str, url: str, workers: int | None, storage_options: dict[str, Any]) -> None:
    """Upload RELEASE to URL (a directory or s3://bucket/prefix), verify it there, manifest last."""
    with ProgressBars() as bars:
        report = publish_release(release_dir, url, workers=workers, storage_options=storage_options, progress=bars)
    click.echo(f"published release {report.version} to {url}: {report.checked} files verified; "
               f"open it with uwlpd.open_dataset({url.rstrip('/')}/dataset.zarr)")


def _site_builder(workers: int, progress: ProgressBars) -> SiteBuilder:
    def build(store: Path, folder: Path) -> None:
        build_site(store, folder, workers=workers, progress=progress)

    return build


def register(group: click.Group) -> None:
    """Add the commands to the CLI."""
    group.add_command(release)
