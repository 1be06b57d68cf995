"""Worker processes that die: one item fails, the others go on, no traceback."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import uwlpd
from uwlpd.ingest.workers import WorkerDied, run_in_processes
from uwlpd.store.validate import validate_dataset


def _work(item: str, doomed: dict[str, int]) -> str:
    """``item`` upper-cased; an item in ``doomed`` ends its worker (a signal, or an exit code)."""
    how = doomed.get(item)
    if how is not None and how < 0:
        os.kill(os.getpid(), -how)
        time.sleep(10)
    if how is not None:
        os._exit(how)
    return item.upper()


def test_a_killed_worker_costs_its_item_only() -> None:
    items = ["a", "b", "c", "d", "e", "f"]
    doomed = {"b": -signal.SIGKILL, "e": 3}
    results = dict(run_in_processes(_work, items, (doomed,), workers=2))
    assert set(results) == set(items)
    assert {k: v for k, v in results.items() if not isinstance(v, WorkerDied)} == {"a": "A", "c": "C", "d": "D",
                                                                                   "f": "F"}
    assert results["b"] == WorkerDied("b", -9) and results["b"].describe() == "worker died: signal 9 (SIGKILL)"
    assert isinstance(results["e"], WorkerDied) and results["e"].describe() == "worker died: exit code 3"
    assert multiprocessing.active_children() == []


def test_closing_early_leaves_no_process_behind() -> None:
    results = run_in_processes(_work, ["a", "b", "c", "d"], ({},), workers=2)
    first = next(results)
    results.close()
    assert first[0] in {"a", "b"} and first[1] == first[0].upper()
    assert multiprocessing.active_children() == []


def _workers_of(pid: int) -> list[int]:
    """The spawned worker processes (not the resource tracker) whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
            found.append(int(entry))
    return found


@pytest.mark.parametrize("keep_going", [True, False], ids=["keep-going", "stop"])
def test_kill_9_of_a_worker_is_a_failed_trial(recordings: list[Path], calibration: Path, tmp_path: Path,
                                              keep_going: bool) -> None:
    """Each worker holds a recording from the moment it starts, so a worker killed at once
    costs exactly that recording; with --keep-going the other three are written."""
    out = tmp_path / "ds.zarr"
    command = [sys.executable, "-m", "uwlpd.cli", "ingest", *map(str, recordings), "--calibration", str(calibration),
               "-o", str(out), "--workers", "2", *(["--keep-going"] if keep_going else [])]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (workers := _workers_of(proc.pid)) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert workers, "no worker process appeared"
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 1, stdout + stderr
    assert "Traceback" not in stdout + stderr and "BrokenProcessPool" not in stdout + stderr
    failed = [line for line in stderr.splitlines() if "FAILED" in line]
    assert len(failed) == 1 and failed[0].endswith(": worker died: signal 9 (SIGKILL)"), stderr
    with uwlpd.open_dataset(out) as ds:
        written = set(ds.trial_ids)
    dead = next(r for r in recordings if str(r) in failed[0])
    assert dead.name not in written
    if keep_going:
        assert written == {r.name for r in recordings} - {dead.name}
        assert "3 written, 0 skipped, 1 failed" in stderr
    assert validate_dataset(str(out)).ok
