"""The benchmark and result commands of docs/benchmarks.md and docs/results.md, each run as a
real process of this venv's Python with its smallest sizes appended (argparse takes the last
value), and their synopses checked against the tools' options and defaults.

A benchmark's verdict on this machine's speed is not a test result: tools that exit non-zero
when a timing misses its target (``bench_query.py``) are accepted with that exit status, never
with a wrong result. Timings are not looked at.

The tools run two at a time (``tool_runs``, started with the first test of this module), as
processes of their own on the machine's two cores; each test then checks its tools' output.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.docs.markdown import ROOT, find, runs
from tests.docs.shell import check_tool_synopsis, doc_python, python, synopsis_lines, synopsis_words

SHARED = ROOT.parent / "shared" / "data"

QUICK: dict[str, list[str]] = {
    "tools/bench_store.py": ["--frames", "32", "--reads", "500", "--repeats", "1"],
    "tools/bench_ingest.py": ["--frames", "40", "--repeat", "1"],  # on the inputs of ``ingest_inputs``
    "tools/bench_jpeg_bindings.py": ["--rounds", "1"],
    "tools/bench_color.py": ["--tries", "1", "--reads", "100", "--settings", "lossless,jpeg:90", "--no-loader"],
    "tools/bench_loaders.py": ["--frames", "34", "--trials", "1"],  # a 32-frame window after sync
    "tools/bench_site.py": ["--trials", "2", "--frames-each", "16"],
    "tools/bench_synth.py": ["--frames", "4"],
    "tools/bench_release.py": ["--trials", "1", "--frames", "8", "--repeat", "1"],
    "tools/train_vs_baseline.py": ["--train-trials", "1", "--test-trials", "1", "--frames", "12", "--scale", "0.25",
                                   "--size", "64x48", "--crop", "32", "--pretrain-steps", "1", "--steps", "1",
                                   "--batch-size", "1"],
}
"""The smallest sizes of each tool, appended to the docs' command line."""

NEEDS_SHARED = {"tools/bench_jpeg_bindings.py"}
"""Tools that read the real frames of ``../shared/data`` (skipped where it is absent)."""

STORE = "nice -n -10 .venv/bin/python tools/bench_store.py"
INGEST = ".venv/bin/python tools/bench_ingest.py"
COLOR = ".venv/bin/python tools/bench_jpeg_bindings.py"
SITE = "nice -n -10 .venv/bin/python tools/bench_site.py"
RESULTS = ".venv/bin/python tools/train_vs_baseline.py"


def _lines(first: str, path: str = "docs/benchmarks.md") -> list[list[str]]:
    """The command lines of a block, the ``[...]`` of a synopsis checked and dropped."""
    out = []
    for line in synopsis_lines(find(path, first).text):
        words = synopsis_words(line)
        start = next(i for i, w in enumerate(words) if w.text.startswith("tools/"))
        check_tool_synopsis(words[start:])
        out.append([w.text for w in words if not w.optional])
    return out


@dataclass
class ToolRun:
    """One docs line running a tool, with what is appended to it, and its process once done."""

    words: list[str]
    extra: list[str]
    done: Future[subprocess.CompletedProcess[str]] | None = None

    @property
    def tool(self) -> str:
        return doc_python(self.words)[0]

    def output(self) -> str:
        """Its stdout, once it exited 0 (skips a tool whose real data is absent)."""
        if self.done is None:
            pytest.skip(f"{self.tool} reads {SHARED}, which is absent")
        done = self.done.result()
        assert done.returncode == 0, f"{shlex.join(self.words)}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        return done.stdout


@pytest.fixture(scope="module")
def ingest_inputs(workspace: Path) -> str:
    """Inputs for ``tools/bench_ingest.py --keep DIR``, which reuses the trials under ``DIR/raw/``
    and ``DIR/calib.json`` it finds: two demo recordings and the demo's calibration (making its
    own, two full-size trials and a full-size board recording, takes a minute)."""
    keep = workspace / "bench-ingest"
    (keep / "raw").mkdir(parents=True)
    for name in ("synth-0000-0000", "synth-0000-0001"):
        (keep / "raw" / name).symlink_to(workspace / "uwlpd-demo" / "raw" / name)
    (keep / "calib.json").symlink_to(workspace / "uwlpd-demo" / "calibration" / "calib.json")
    return str(keep)


@pytest.fixture(scope="module")
def tool_runs(ingest_inputs: str, demo_dataset: str, tmp_path_factory: pytest.TempPathFactory
              ) -> Iterator[dict[str, ToolRun]]:
    """Every tool line of docs/benchmarks.md and docs/results.md, started two at a time (the
    longest first), with the small sizes of ``QUICK`` and the extra options given here."""
    plain, codecs = _lines(STORE)
    assert plain[-1] == "tools/bench_store.py" and codecs == [*plain, "--codecs"]
    bindings, color, color_ingest, loaders = _lines(COLOR)
    (results,) = _lines(f"{RESULTS} --out /tmp/res3", "docs/results.md")
    assert results[-2:] == ["--out", "/tmp/res3"]
    out = tmp_path_factory.mktemp("results") / "res3"
    runs = {
        "results": ToolRun(results, ["--out", str(out)]),
        "loaders": ToolRun(loaders, []),
        "color": ToolRun(color, []),
        # the --codecs line: the plain line's table and the codec table; zarr-python's own path is
        # the slowest contender and left out
        "store": ToolRun(codecs, ["--backends", "zarr,hdf5"]),
        "site": ToolRun(_lines(SITE)[0], ["--dataset", demo_dataset, "--keep", str(out.parent / "site")]),
        "ingest": ToolRun(_lines(INGEST)[0], ["--keep", ingest_inputs]),
        "color-ingest": ToolRun(color_ingest, ["--keep", ingest_inputs]),
        "bindings": ToolRun(bindings, []),
        # named in docs/benchmarks.md's text, in no block
        "synth": ToolRun([".venv/bin/python", "tools/bench_synth.py"], []),
        "release": ToolRun([".venv/bin/python", "tools/bench_release.py"], []),
    }
    with ThreadPoolExecutor(2) as pool:
        for run in runs.values():
            if run.tool not in NEEDS_SHARED or SHARED.is_dir():
                args = doc_python(run.words)
                run.done = pool.submit(python, [*args, *QUICK[run.tool], *run.extra])
        yield runs


@runs(("docs/benchmarks.md", STORE))
@pytest.mark.slow
def test_the_storage_benchmark_runs(tool_runs: dict[str, ToolRun]) -> None:
    out = tool_runs["store"].output()
    for row in ("np.save", "uwlpd zarr", "uwlpd hdf5", "labels/liquid"):
        assert row in out, (row, out)


def _check_ingest_output(out: str, codec: str) -> None:
    assert f"color codec {codec}" in out and "ratio pipeline / floor" in out, out
    assert "2 workers, 2 trials" in out and out.count("mean IoU") == 2, out


@runs(("docs/benchmarks.md", INGEST))
@pytest.mark.slow
def test_the_ingest_benchmark_runs(tool_runs: dict[str, ToolRun]) -> None:
    _check_ingest_output(tool_runs["ingest"].output(), "lossless")


@runs(("docs/benchmarks.md", COLOR))
@pytest.mark.slow
def test_the_color_codec_benchmarks_run(tool_runs: dict[str, ToolRun]) -> None:
    out = tool_runs["color"].output()
    assert "jpeg:90" in out and "lossless" in out, out
    _check_ingest_output(tool_runs["color-ingest"].output(), "jpeg:90")
    pytest.importorskip("torch")
    out = tool_runs["loaders"].output()
    assert "color jpeg:90" in out and "rgb frames" in out, out
    assert "imagecodecs" in tool_runs["bindings"].output()  # last: it skips where ../shared/data is absent


@runs(("docs/benchmarks.md", SITE))
@pytest.mark.slow
def test_the_site_benchmark_runs_on_a_given_dataset(tool_runs: dict[str, ToolRun]) -> None:
    out = tool_runs["site"].output()
    assert "assets" in out and "rebuild" in out.lower(), out


@pytest.mark.slow
def test_the_benchmarks_named_in_the_text_run(tool_runs: dict[str, ToolRun]) -> None:
    text = (ROOT / "docs" / "benchmarks.md").read_text()
    for name, shows in (("synth", "generation (render+write)"), ("release", "ratio (uwlpd speed / sha256sum speed)")):
        assert f"`{tool_runs[name].tool}`" in text
        assert shows in tool_runs[name].output()


@pytest.fixture(scope="module")
def results_run(tool_runs: dict[str, ToolRun]) -> dict[str, object]:
    """docs/results.md's command's report (``--out`` in a temporary folder, the smallest sizes)."""
    tool_runs["results"].output()
    out = Path(tool_runs["results"].extra[1])
    report: dict[str, object] = json.loads((out / "results.json").read_text())
    report["out"] = str(out)
    return report


@runs(("docs/results.md", RESULTS))
@pytest.mark.slow
def test_the_results_command_trains_and_evaluates(results_run: dict[str, object]) -> None:
    results = results_run["results"]
    assert set(results) == {"fcn", "baseline", "baseline@400x300"}  # type: ignore[arg-type]
    for summary in results.values():  # type: ignore[attr-defined]
        assert set(summary["auc"]) == {"0", "1", "2", "4", "8"} and summary["trials"] == ["synth-0000-0001"]


def _shown_commands(block: str, out: str) -> list[list[str]]:
    """The block's command lines with ``OUT`` the results folder."""
    return [shlex.split(line.replace("OUT/", f"{out}/")) for line in synopsis_lines(block)]


@runs(("docs/results.md", "uwlpd synth calibration OUT/cal"))
@pytest.mark.slow
def test_the_commands_listed_are_those_the_tool_ran(results_run: dict[str, object],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Option by option, with the block's ``...`` standing for the trials and queries left out
    and the run's smaller sizes in place of the defaults."""
    out = str(results_run["out"])
    shown = _shown_commands(find("docs/results.md", "uwlpd synth calibration OUT/cal").text, out)
    ran = [shlex.split(c) for c in results_run["commands"]]  # type: ignore[attr-defined]
    assert [c[:2] for c in ran] == [c[:2] for c in shown], ([c[:2] for c in ran], [c[:2] for c in shown])
    small = set(QUICK["tools/train_vs_baseline.py"][0::2])
    for a, b in zip(shown, ran, strict=True):
        _same_options(a, b, small)


def _same_options(shown: list[str], ran: list[str], small: set[str]) -> None:
    """The same command, positional arguments and options; ``...`` in the block stands for more
    recordings of the same form (and ``'...same...'`` for the query above it), and the options
    in ``small`` were given smaller values here."""
    def split(words: list[str]) -> tuple[list[str], dict[str, str]]:
        positional, options, i = [], {}, 0
        while i < len(words):
            if words[i].startswith("-"):
                options[words[i]] = words[i + 1]
                i += 2
            else:
                positional.append(words[i])
                i += 1
        return positional, options

    assert shown[:2] == ran[:2]
    (pos_a, opt_a), (pos_b, opt_b) = split(shown[2:]), split(ran[2:])
    if "..." in pos_a:
        form = re.compile(re.sub(r"\d+", r"\\d+", re.escape(pos_a[0])))
        assert pos_b and all(form.fullmatch(p) for p in pos_b), (shown, ran)
    else:
        assert pos_a == pos_b, (shown, ran)
    assert set(opt_a) == set(opt_b), (shown, ran)
    for flag, value in opt_a.items():
        if value == "...same..." or flag in small:
            continue
        assert opt_b[flag] == value, (flag, shown, ran)
