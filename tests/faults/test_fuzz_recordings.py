"""Seeded fuzz of recordings: bit flips and truncations of one small synthetic trial.

Every damaged copy is ingested (``convert_recording``: read, sync, ground truth) in a spawned
worker with a per-case timeout. A case passes when it is a typed :class:`UwlpdError` naming the
file, or gives data identical to the clean ingest: arrays, and metadata but for provenance
(which records the damaged file's digest). A traceback, a hang or different data fails it.

MCAP chunks carry CRC-32s, so no flip may change the data. A ROS 1 bag carries none: a flip
inside a message's bytes (pixels, a stamp) reads as data; the bag test asserts that only such
flips pass unseen and that every truncation is an error.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import shutil
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.ingest.conftest import truth_calibration, write_trials

SEED = 11
CASE_TIMEOUT_S = 60.0

Case = tuple[str, int, int]
"""(kind, offset or length, bit): ``("flip", 1234, 5)`` or ``("truncate", 1234, 0)``."""


EDGE_BYTES = 4096
"""Half the flips land in the first or last 4 KiB: the header, the start of the first chunk or
record, the summary, index and footer, which uniform offsets in a file of image data rarely hit."""


def cases(size: int, count: int, seed: int = SEED) -> list[Case]:
    """``count`` seeded cases on a file of ``size`` bytes: half truncations at a uniform length,
    half bit flips, of which every other one at a uniform offset and the rest near an end."""
    rng = np.random.default_rng(seed)
    out: list[Case] = []
    for i in range(count):
        if i % 2:
            out.append(("truncate", int(rng.integers(0, size)), 0))
            continue
        edge = int(rng.integers(0, EDGE_BYTES))
        offset = int(rng.integers(0, size)) if i % 4 == 0 else (edge if i % 8 == 2 else size - 1 - edge)
        out.append(("flip", offset, int(rng.integers(0, 8))))
    return out


def damaged(data: bytes, case: Case) -> bytes:
    kind, where, bit = case
    if kind == "truncate":
        return data[:where]
    out = bytearray(data)
    out[where] ^= 1 << bit
    return bytes(out)


def digest(converted: Any) -> str:
    """sha256 of a converted trial: metadata without provenance, then every array's dtype, shape, bytes."""
    h = hashlib.sha256(json.dumps(converted.meta.model_dump(mode="json", exclude={"provenance"}),
                                  sort_keys=True).encode())
    for name in sorted(converted.arrays):
        array = np.ascontiguousarray(converted.arrays[name])
        h.update(f"{name} {array.dtype} {array.shape}".encode())
        h.update(array.tobytes())
    return h.hexdigest()


def run_case(trial: str, calibration: str, case: Case | None, work: str) -> tuple[str, str, str]:
    """Ingest a copy of ``trial`` damaged by ``case`` (``None``: clean), in a worker.

    Returns:
        ``("data", digest, "")``, ``("error", error type, message)`` for a ``UwlpdError``, or
        ``("traceback", error type, the traceback)`` for anything else.
    """
    from uwlpd.calib.calibrate import load_calibration
    from uwlpd.errors import UwlpdError
    from uwlpd.ingest.trial import convert_recording

    source = Path(trial)
    target = Path(work) / ("clean" if case is None else f"{case[0]}-{case[1]}-{case[2]}") / source.name
    shutil.copytree(source, target)
    try:
        (recording,) = [p for p in target.iterdir() if p.suffix in (".mcap", ".bag")]
        if case is not None:
            recording.write_bytes(damaged(recording.read_bytes(), case))
        try:
            converted = convert_recording(str(target), load_calibration(calibration).meta)
        except UwlpdError as exc:
            return "error", type(exc).__name__, str(exc).replace(str(recording), "RECORDING")
        except Exception as exc:
            return "traceback", type(exc).__name__, traceback.format_exc()
        return "data", digest(converted), ""
    finally:
        shutil.rmtree(target.parent, ignore_errors=True)


def run_all(trial: Path, calibration: Path, all_cases: list[Case | None], work: Path) -> list[tuple[str, str, str]]:
    """Every case in two spawned workers; a case that does not finish in time is a ``hang``."""
    pool = multiprocessing.get_context("spawn").Pool(2)
    try:
        pending = [pool.apply_async(run_case, (str(trial), str(calibration), c, str(work))) for c in all_cases]
        results = []
        for job in pending:
            try:
                results.append(job.get(timeout=CASE_TIMEOUT_S))
            except multiprocessing.TimeoutError:
                results.append(("hang", "", ""))
        return results
    finally:
        pool.terminate()
        pool.join()


def _recording(trial: Path) -> Path:
    (path,) = [p for p in trial.iterdir() if p.suffix in (".mcap", ".bag")]
    return path


def _check(results: list[tuple[str, str, str]], clean: str, all_cases: list[Case]) -> dict[str, list[Case]]:
    """Cases by outcome (``error``, ``identical``, ``different``); tracebacks and hangs fail here."""
    by: dict[str, list[Case]] = {"error": [], "identical": [], "different": []}
    for case, (outcome, value, detail) in zip(all_cases, results, strict=True):
        assert outcome not in ("traceback", "hang"), f"{case}: {outcome} {value}\n{detail}"
        if outcome == "error":
            assert detail.startswith("RECORDING"), f"{case}: {value} does not name the file: {detail}"
            by["error"].append(case)
        else:
            by["identical" if value == clean else "different"].append(case)
    return by


@pytest.fixture(scope="module")
def calibration_of(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    """One small trial per format with its generator-truth calibration."""
    out = {}
    for fmt in ("mcap", "ros1"):
        root = tmp_path_factory.mktemp(fmt)
        (trial,) = write_trials(root / "raw", 1, fmt=fmt)
        out[fmt] = trial, truth_calibration(trial, root / "calib.json")
    return out


def test_40_mcap_flips_and_truncations_are_errors_or_identical(calibration_of: dict[str, tuple[Path, Path]],
                                                               tmp_path: Path) -> None:
    trial, calibration = calibration_of["mcap"]
    all_cases = cases(_recording(trial).stat().st_size, 40)
    clean, *results = run_all(trial, calibration, [None, *all_cases], tmp_path)
    assert clean[0] == "data", clean
    by = _check(results, clean[1], all_cases)
    assert by["different"] == [], f"silent differences: {by['different']}"
    assert all(c in by["error"] for c in all_cases if c[0] == "truncate")


def _message_spans(bag: Path) -> list[tuple[int, int]]:
    """Where each message's serialized bytes lie in the (uncompressed) bag."""
    from rosbags.rosbag1 import Reader

    data = bag.read_bytes()
    spans = []
    with Reader(bag) as reader:
        for _conn, _t, raw in reader.messages():
            start = data.find(bytes(raw))
            assert start >= 0
            spans.append((start, start + len(raw)))
    return spans


def test_ros1_bag_truncations_are_errors_and_only_message_bytes_flip_unseen(
    calibration_of: dict[str, tuple[Path, Path]], tmp_path: Path
) -> None:
    trial, calibration = calibration_of["ros1"]
    bag = _recording(trial)
    all_cases = cases(bag.stat().st_size, 16, seed=SEED + 1)
    clean, *results = run_all(trial, calibration, [None, *all_cases], tmp_path)
    assert clean[0] == "data", clean
    by = _check(results, clean[1], all_cases)
    assert all(c in by["error"] for c in all_cases if c[0] == "truncate")
    spans = _message_spans(bag)
    for kind, offset, _bit in by["different"]:
        assert kind == "flip" and any(a <= offset < b for a, b in spans), f"flip at {offset} outside any message"
