"""docs/cli.md: the Python progress example prints what its comment says, on the demo dataset."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.docs.markdown import exec_snippet, find, runs

PROGRESS = "import uwlpd\nfrom uwlpd.store.convert import convert_dataset"


@runs(("docs/cli.md", PROGRESS))
def test_the_progress_example_prints_one_line_per_trial(room: Callable[..., Path],
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    import uwlpd

    where = room("progress")
    snippet = find("docs/cli.md", PROGRESS).text
    exec_snippet(snippet, "docs/cli.md", {})
    with uwlpd.open_dataset(str(where / "uwlpd-demo" / "dataset.zarr")) as ds:
        ids = list(ds.trial_ids)
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"convert: {k}/{len(ids)} trial ({tid})" for k, tid in enumerate(ids, 1)]
    first, last = re.findall(r"convert: \d+/\d+ trial \([\w-]+\)", snippet.splitlines()[-1])
    assert (first, last) == (lines[0], lines[-1])  # the comment shows the first and the last line
    with uwlpd.open_dataset(str(where / "copy.h5")) as copy:
        assert list(copy.trial_ids) == ids
