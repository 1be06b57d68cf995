"""Two ``uwlpd ingest`` writers at once, many times: the figure in docs/reliability.md.

For Zarr and HDF5, into a new and into an existing dataset, start two ingests of different
recordings at the same moment, RUNS times, and count the runs that wrote all their trials, the
runs that failed with the lock message, anything else, and trials lost or half-written (a
``validate --deep`` problem, or a trial of a successful run missing). Run::

    PYTHONPATH=. .venv/bin/python tools/fault_writers.py --runs 20
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from tests.faults.test_writers import race
from tests.ingest.conftest import truth_calibration, write_trials
from uwlpd.ingest.batch import ingest
from uwlpd.store.dataset import open_dataset
from uwlpd.store.validate import validate_dataset

LOCK_MESSAGE = "is being written by pid"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        recordings = write_trials(root / "raw", 4)
        calibration = truth_calibration(recordings[0], root / "calib.json")
        for suffix in ("zarr", "h5"):
            for existing in (False, True):
                counts = {"written": 0, "locked": 0, "other": 0, "lost": 0}
                for run in range(args.runs):
                    out = root / f"run-{suffix}-{existing}-{run}" / f"ds.{suffix}"
                    out.parent.mkdir()
                    before: set[str] = set()
                    groups = [recordings[:2], recordings[2:]]
                    if existing:
                        ingest([str(recordings[0])], str(calibration), str(out))
                        before, groups = {recordings[0].name}, [recordings[1:3], recordings[3:]]
                    expected = set(before)
                    for code, err, ids in race(out, groups, calibration):
                        if code == 0:
                            counts["written"] += 1
                            expected |= set(ids)
                        elif code == 1 and LOCK_MESSAGE in err and "Traceback" not in err:
                            counts["locked"] += 1
                        else:
                            counts["other"] += 1
                    report = validate_dataset(str(out), deep=True)
                    with open_dataset(out) as ds:
                        counts["lost"] += len(expected - set(ds.trial_ids)) + len(report.problems)
                kind = "existing" if existing else "new"
                print(f"{suffix:4} {kind:8} runs={args.runs} writers={2 * args.runs} " +
                      " ".join(f"{k}={v}" for k, v in counts.items()), flush=True)


if __name__ == "__main__":
    main()
