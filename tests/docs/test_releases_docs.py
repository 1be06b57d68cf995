"""docs/browse.md and docs/releases.md on the demo dataset: the site and its layout, a release
with a site (1.0.0, as docs/browse.md builds it) and one with splits and that parent (1.1.0, as
docs/releases.md builds it), the card, the Hub tables, splits, verify, signing, diff and publish
(to a folder, and to S3 on the suite's local S3 server as the docs' environment recipe says)."""

from __future__ import annotations

import json
import os
import re
import shlex
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.docs.markdown import commands, exec_snippet, find, runs
from tests.docs.shell import check_synopsis, fill, python, subprocess_env, synopsis_lines, uwlpd

BROWSE = "uwlpd browse DATASET -o SITE/"
BUILD = "uwlpd release build DATASET --version 1.1.0"
DATASET = "uwlpd-demo/dataset.zarr"


@pytest.fixture(scope="module")
def releases(workspace: Path) -> Iterator[Path]:
    """A room holding ``site/`` and ``releases/1.0.0`` (docs/browse.md's two lines, ``X.Y.Z`` =
    1.0.0) and ``releases/1.1.0`` (docs/releases.md's build, its parent the 1.0.0 release)."""
    path = workspace / "rooms" / "releases"
    path.mkdir(parents=True)
    (path / "uwlpd-demo").symlink_to(workspace / "uwlpd-demo")
    values = {"DATASET": DATASET, "SITE/": "site/", "X.Y.Z": "1.0.0", "RELEASE/": "releases/1.0.0"}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(path)
        for line in synopsis_lines(find("docs/browse.md", BROWSE).text):
            uwlpd(fill(check_synopsis(line), values))
        for words in commands(find("docs/releases.md", BUILD).text):
            uwlpd(fill(words, values))
        yield path


@runs(("docs/browse.md", BROWSE), ("docs/browse.md", "SITE/"))
def test_the_site_holds_the_layout_shown(releases: Path) -> None:
    import uwlpd

    with uwlpd.open_dataset(DATASET) as ds:
        ids = {"trials": ds.trial_ids, "calibrations": ds.calibration_ids}
    for site in (releases / "site", releases / "releases" / "1.0.0" / "site"):
        for pattern in _layout_paths(find("docs/browse.md", "SITE/").text):
            kind = pattern.split("/")[0]
            for one in ids.get(kind, [""]):
                name = pattern.replace("<id>", one).replace("NNN", "000")
                assert (site / name).is_file(), f"{site}: {name} missing"


def _layout_paths(layout: str) -> list[str]:
    """The file paths of a layout block: ``a/b.css, c.js`` is two files of ``a/``."""
    paths: list[str] = []
    for line in layout.splitlines()[1:]:
        items = re.split(r"\s{2,}", line.strip())[0].split(", ")
        paths.append(items[0])
        for item in items[1:]:
            paths.append(item if "/" in item else f"{paths[-1].rsplit('/', 1)[0]}/{item}")
    return paths


@runs(("docs/releases.md", "RELEASE/"), ("docs/releases.md", BUILD))
def test_the_releases_hold_the_files_listed(releases: Path) -> None:
    listed = re.findall(r"^  (\S+)", find("docs/releases.md", "RELEASE/").text, flags=re.M)
    assert "manifest.json" in listed and "site/" in listed
    held = set()
    for version in ("1.0.0", "1.1.0"):
        names = {p.name + ("/" if p.is_dir() else "") for p in (releases / "releases" / version).iterdir()}
        assert names <= set(listed) | {"manifest.json.sig"}, names - set(listed)
        held |= names
    assert held >= set(listed) - {"dataset.h5", "manifest.json.sig"}
    manifest = json.loads((releases / "releases" / "1.1.0" / "manifest.json").read_text())
    assert manifest["parent"]["version"] == "1.0.0" and set(manifest["splits"]) == {"train", "test"}


def _front_matter(release: Path) -> dict[str, Any]:
    text = (release / "README.md").read_text()
    assert text.startswith("---\n")
    data: dict[str, Any] = yaml.safe_load(text.split("---\n")[1])
    return data


@runs(("docs/releases.md", "pretty_name: uwlpd-test"))
def test_the_card_starts_with_the_metadata_shown(releases: Path) -> None:
    shown = yaml.safe_load(find("docs/releases.md", "pretty_name: uwlpd-test").text)
    real = _front_matter(releases / "releases" / "1.1.0")
    assert list(real) == list(shown)
    assert real["pretty_name"] == "uwlpd-demo" and real["version"] == "1.1.0"
    for key in ("task_categories", "size_categories", "tags", "configs"):
        assert real[key] == shown[key], key
    assert real["license"] == real["license"].lower()


@runs(("docs/releases.md", "from datasets import load_dataset"))
def test_the_hub_snippet_loads_the_tables(releases: Path, hf: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    import uwlpd

    monkeypatch.chdir(releases)
    names: dict[str, object] = {}
    exec_snippet(find("docs/releases.md", "from datasets import load_dataset").text, "docs/releases.md", names)
    with uwlpd.open_dataset(DATASET) as ds:
        assert sorted(names["trials"]["trial_id"]) == ds.trial_ids  # type: ignore[index]
        assert len(names["frames"]) == len(ds.frames)  # type: ignore[arg-type]
    assert names["test_ids"] == set() and len(names["test_frames"]) == 0  # type: ignore[arg-type]
    assert len(names["members"]) == len(names["trials"])  # type: ignore[arg-type]  # every trial is in "train"


@runs(("docs/releases.md", "import uwlpd"))
def test_the_splits_snippet_resolves_the_release_s_splits(releases: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(releases)
    values = exec_snippet(find("docs/releases.md", "import uwlpd").text,
                          "docs/releases.md", {})
    splits, *ids = values
    assert splits == {"train": 'domain == "robot" and collection != "test"', "test": 'collection == "test"'}
    assert ids == [[], []]  # the demo's trials are all of collection "new"


@runs(("docs/releases.md", "uwlpd release verify RELEASE"), ("docs/releases.md", "uwlpd release keygen"),
      ("docs/releases.md", "uwlpd release diff A B"), ("docs/releases.md", "uwlpd release publish RELEASE URL"))
def test_verify_sign_diff_and_publish_as_shown(releases: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(releases)
    (line,) = synopsis_lines(find("docs/releases.md", "uwlpd release verify RELEASE").text)
    assert "verified" in uwlpd(fill(check_synopsis(line), {"RELEASE": "releases/1.1.0"})).stdout.lower()
    for words in commands(find("docs/releases.md", "uwlpd release keygen").text):
        uwlpd(words)
    assert (releases / "keys" / "uwlpd.pub").is_file() and (releases / "releases/1.1.0/manifest.json.sig").is_file()
    (line,) = synopsis_lines(find("docs/releases.md", "uwlpd release diff A B").text)
    required = check_synopsis(line)
    values = {"A": "releases/1.0.0", "B": "releases/1.1.0"}
    text = uwlpd(fill(required, values)).stdout
    assert re.fullmatch(r"1\.0\.0 -> 1\.1\.0: 0 added, 0 removed, 0 changed, 4 unchanged trials\n", text), text
    shown = json.loads(uwlpd([*fill(required, values), "--json"]).stdout)
    assert (shown["a_version"], shown["b_version"], shown["unchanged"]) == ("1.0.0", "1.1.0", 4)
    (line,) = synopsis_lines(find("docs/releases.md", "uwlpd release publish RELEASE URL").text)
    uwlpd(fill(check_synopsis(line), {"RELEASE": "releases/1.1.0", "URL": "published/1.1.0"}))
    uwlpd(["release", "verify", "published/1.1.0", "--public-key", "keys/uwlpd.pub"])


@runs(("docs/releases.md", "export AWS_ACCESS_KEY_ID="))
def test_publishing_to_s3_with_the_environment_shown(releases: Path, s3_endpoint: str,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The recipe against the suite's S3 server: ``...`` are its credentials, the endpoint its
    address, and its bucket is called ``bucket`` as in the docs."""
    import fsspec

    monkeypatch.chdir(releases)
    fsspec.filesystem("s3").mkdirs("bucket", exist_ok=True)
    export, publish, check = (line for line in find("docs/releases.md", "export AWS_ACCESS_KEY_ID=").text.splitlines())
    env = {}
    for assignment in shlex.split(export)[1:]:
        name, _, value = assignment.partition("=")
        env[name] = os.environ[name] if value == "..." else s3_endpoint
    assert set(env) == {"AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_ENDPOINT_URL"}
    uwlpd(shlex.split(publish), env=env)
    words = shlex.split(check)
    assert words[:2] == ["python", "-c"]
    done = python(words[1:], env=subprocess_env(**env))
    assert done.returncode == 0, done.stderr
    assert "s3://bucket/uwlpd/1.1.0/dataset.zarr" in done.stdout
    verified = uwlpd(["release", "verify", "s3://bucket/uwlpd/1.1.0"], env=env)
    assert "verified" in verified.stdout.lower()
