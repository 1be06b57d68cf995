"""docs/reliability.md: the message a second writer gets, from a real second writer."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from tests.docs.markdown import find, runs
from tests.docs.shell import subprocess_env, uwlpd

HOLD = """
import sys, time
import uwlpd
writer = uwlpd.create_dataset("ds.h5", {"name": "held"})
print("holding", flush=True)
sys.stdin.read()
writer.close()
"""
"""A writer of ``ds.h5`` that holds its lock until its stdin closes."""


@runs(("docs/reliability.md", "error: /data/ds.h5 is being written by pid"))
def test_a_second_writer_gets_the_message_shown(room: Callable[..., Path]) -> None:
    where = room("second-writer")
    shown = find("docs/reliability.md", "error: /data/ds.h5 is being written by pid").text
    holder = subprocess.Popen([sys.executable, "-c", HOLD], cwd=where, env=subprocess_env(), text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "holding\n", holder.stderr
        recording = str(where / "uwlpd-demo" / "raw" / "synth-0000-0000")
        calib = str(where / "uwlpd-demo" / "calibration" / "calib.json")
        result = uwlpd(["ingest", recording, "--calibration", calib, "-o", "ds.h5"], ok=False)
    finally:
        holder.communicate("", timeout=60)
    assert result.exit_code == 1 and result.stdout == ""
    # the docs wrap the one line; the folder (ingest names the dataset by its absolute path), pid,
    # host and time are this holder's
    pattern = re.escape(" ".join(shown.split()).replace("/data/", f"{where}/"))
    for value in ("4242", "host-1", "2025-01-01T10:00:00Z"):
        pattern = pattern.replace(re.escape(value), r"\S+")
    assert re.fullmatch(pattern, " ".join(result.stderr.split())), result.stderr
    assert f"pid {holder.pid} on " in result.stderr
