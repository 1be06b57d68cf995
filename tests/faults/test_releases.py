"""kill -9 of ``release build`` and ``release publish`` at seeded moments, then a rerun.

Each run is a subprocess that counts its I/O events (file copies and uploads, renames, file
hashes, trial digests) and SIGKILLs itself at event N; at a copy it first writes half the file,
as a kill in the middle of a write would. N is drawn with a seeded RNG over the events a full
run makes (counted by a first, unkilled run), plus the last event (the final rename or the
manifest write), plus one kill from outside at a seeded delay. After every kill: nothing is
visible at the output, or the output is something ``release verify`` calls incomplete, or a
release that verifies. Then a rerun completes, and the tree is listed: nothing but the release.
Publish is killed on a local target (a ``memory://`` target dies with its process; an
interrupted in-process publish to ``memory://`` is in tests/release/test_staging.py).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.release.conftest import robot, write_dataset
from uwlpd.errors import ReleaseExistsError
from uwlpd.release import build_release, publish_release, read_manifest, verify_release
from uwlpd.release.manifest import MANIFEST_NAME
from uwlpd.store.validate import validate_dataset

REPO = Path(__file__).resolve().parents[2]
SEEDS = range(4)
SPLITS = {"test": 'collection == "test"'}

CHILD = r'''
import json, os, shutil, signal, sys, threading
import uwlpd.release.digest as digest
import uwlpd.release.hashing as hashing
from uwlpd.release import build_release, publish_release

kill_at, job = int(sys.argv[1]), json.loads(sys.argv[2])
count = 0
lock = threading.Lock()

def event(before=None):
    global count
    with lock:
        count += 1
        now = count
    if now == kill_at:
        if before is not None:
            before()
        os.kill(os.getpid(), signal.SIGKILL)

def half_copy(src, dst, *args, **kwargs):
    with open(src, "rb") as fh:
        data = fh.read()
    with open(dst, "wb") as fh:
        fh.write(data[: len(data) // 2])

def wrap(owner, name, before=None):
    original = getattr(owner, name)
    def wrapped(*args, **kwargs):
        event((lambda: before(*args, **kwargs)) if before else None)
        return original(*args, **kwargs)
    setattr(owner, name, wrapped)

wrap(shutil, "copyfile", half_copy)  # the store copy of build, every local upload of publish
wrap(os, "replace")
wrap(os, "rename")
wrap(hashing.FileTree, "hash")
wrap(digest, "group_digest")
if job["kind"] == "build":
    build_release(job["dataset"], job["output"], "1.0.0", splits=job["splits"], workers=1)
else:
    publish_release(job["release"], job["target"], workers=1)
print(json.dumps({"events": count}))
'''


def _child(kill_at: int, job: dict[str, Any]) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen([sys.executable, "-c", CHILD, str(kill_at), json.dumps(job)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def _count(job: dict[str, Any]) -> tuple[int, float]:
    start = time.monotonic()
    proc = _child(0, job)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    return int(json.loads(stdout.strip().splitlines()[-1])["events"]), time.monotonic() - start


def _killed(kill_at: int | None, job: dict[str, Any], delay_s: float = 0.0) -> None:
    """Run the job and see it die by SIGKILL: at event ``kill_at``, or after ``delay_s`` from outside."""
    proc = _child(kill_at or -1, job)
    if kill_at is None:
        time.sleep(delay_s)
        proc.send_signal(signal.SIGKILL)
    _, stderr = proc.communicate(timeout=120)
    if kill_at is None and proc.returncode == 0:
        return  # finished before the signal came: the invariants below still have to hold
    assert proc.returncode == -signal.SIGKILL, stderr


def _tree(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


def _release_files(release: Path) -> list[str]:
    return sorted({*read_manifest(release).files, MANIFEST_NAME})


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A dataset, its release, and the events a full build and a full publish make."""
    root = tmp_path_factory.mktemp("fault-source")
    dataset = write_dataset(root / "ds.zarr", [robot("r0", 0, collection="test"), robot("r1", 1),
                                               robot("r2", 2)])
    reference = root / "reference"
    build_events, build_s = _count({"kind": "build", "dataset": str(dataset), "output": str(reference),
                                    "splits": SPLITS})
    publish_events, publish_s = _count({"kind": "publish", "release": str(reference),
                                        "target": str(root / "published")})
    assert verify_release(root / "published").ok
    return {"dataset": dataset, "reference": reference, "build": (build_events, build_s),
            "publish": (publish_events, publish_s)}


def _moments(kind: str, source: dict[str, Any]) -> list[tuple[int | None, float]]:
    events, seconds = source[kind]
    rng = random.Random(f"release-{kind}")
    points: list[tuple[int | None, float]] = [(rng.randint(1, events), 0.0) for _ in SEEDS]
    points.append((events, 0.0))  # the last event: the final rename, or the manifest write
    points.append((None, rng.uniform(0.2, max(0.3, seconds))))  # from outside, at a seeded delay
    return points


BUILD_CASES = [f"event-{i}" for i in SEEDS] + ["last-event", "timed"]


@pytest.mark.parametrize("case", range(len(BUILD_CASES)), ids=BUILD_CASES)
def test_killed_build_then_rerun(tmp_path: Path, source: dict[str, Any], case: int) -> None:
    kill_at, delay_s = _moments("build", source)[case]
    out = tmp_path / "rel"
    job = {"kind": "build", "dataset": str(source["dataset"]), "output": str(out), "splits": SPLITS}
    _killed(kill_at, job, delay_s)
    visible = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    if kill_at is not None:  # every event falls after the staging directory is made
        assert visible == [] and [p.name for p in tmp_path.glob(".rel.partial-*")]
    if visible:  # finished before the kill: then it is a whole release
        assert visible == ["rel"] and verify_release(out).ok
        with pytest.raises(ReleaseExistsError):
            build_release(source["dataset"], out, "1.0.0", splits=SPLITS)
    else:
        build_release(source["dataset"], out, "1.0.0", splits=SPLITS)
    report = verify_release(out)
    assert report.ok and report.digests_checked == 3
    assert read_manifest(out).trials == read_manifest(source["reference"]).trials
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rel"]  # no staging, no lock left beside it
    assert [p for p in _tree(out) if (out / p).is_file()] == _release_files(out)
    assert validate_dataset(str(source["dataset"])).ok  # the source is only read


PUBLISH_CASES = [f"event-{i}" for i in SEEDS] + ["last-event", "timed"]


@pytest.mark.parametrize("case", range(len(PUBLISH_CASES)), ids=PUBLISH_CASES)
def test_killed_publish_then_rerun(tmp_path: Path, source: dict[str, Any], case: int) -> None:
    kill_at, delay_s = _moments("publish", source)[case]
    target = tmp_path / "pub"
    reference = source["reference"]
    _killed(kill_at, {"kind": "publish", "release": str(reference), "target": str(target)}, delay_s)
    if target.exists():
        report = verify_release(target)
        assert report.incomplete or report.ok, report.problems()
        complete = report.ok
    else:
        complete = False
    if kill_at is not None:  # every event falls after the first upload began
        assert target.exists() and not complete
    if kill_at == source["publish"][0]:  # killed writing the manifest: only its hidden staging is there
        assert [p.name for p in target.glob(".manifest.json.partial-*")] and report.incomplete
    if not complete:
        assert not (target / MANIFEST_NAME).exists()
        assert publish_release(reference, str(target)).ok
    report = verify_release(target)
    assert report.ok and report.digests_checked == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pub"]  # no lock left beside it
    assert [p for p in _tree(target) if (target / p).is_file()] == _release_files(reference)
    assert verify_release(reference).ok  # the source release is only read
