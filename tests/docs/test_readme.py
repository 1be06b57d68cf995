"""README.md's snippet on the demo dataset, and shell completion as README.md and docs/cli.md
tell to set it up."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.docs.markdown import find, runs
from tests.docs.shell import uwlpd


@runs(("README.md", "import uwlpd"))
def test_the_readme_python_snippet_runs_on_the_demo_dataset(room: Callable[..., Path]) -> None:
    room("readme")
    snippet = find("README.md", "import uwlpd").text
    names: dict[str, object] = {}
    exec(compile(snippet, "README.md", "exec"), names)
    assert names["ids"] == ["synth-0000-0001"]
    frames, mask = names["frames"], names["mask"]
    assert isinstance(frames, np.ndarray) and frames.shape[0] == 10 and frames.shape[-1] == 3
    assert isinstance(mask, np.ndarray) and mask.shape == frames.shape[1:3]


COMPLETION = re.compile(r'^eval "\$\((?P<var>_UWLPD_COMPLETE)=(?P<shell>\w+)_source uwlpd\)"$'
                        r"|^(?P<var2>_UWLPD_COMPLETE)=(?P<shell2>\w+)_source uwlpd \| source$")
SOURCE_START = {"bash": "_uwlpd_completion()", "zsh": "#compdef uwlpd", "fish": "function _uwlpd_completion"}


def _completion_lines(block: str) -> list[tuple[str, str]]:
    """(shell, line) of each completion line of a block."""
    out = []
    for raw in block.splitlines():
        line = raw.split("  #")[0].strip()
        match = COMPLETION.match(line)
        assert match, f"not a completion line: {line!r}"
        out.append((match["shell"] or match["shell2"], line))
    return out


def _check_completion(shell: str) -> None:
    result = uwlpd([], env={"_UWLPD_COMPLETE": f"{shell}_source"})
    assert SOURCE_START[shell] in result.stdout, result.stdout[:200]
    if shell == "bash" and shutil.which("bash"):
        # what the eval line does: source the script, then bash knows how to complete uwlpd
        done = subprocess.run(["bash", "-c", 'eval "$1"; complete -p uwlpd', "-", result.stdout],
                              capture_output=True, text=True, check=False)
        assert done.returncode == 0 and "_uwlpd_completion" in done.stdout, done.stderr
    # what the shell asks when "uwlpd rel<TAB>" is typed (fish passes the word, the others its index)
    completions = uwlpd([], env={"_UWLPD_COMPLETE": f"{shell}_complete", "COMP_WORDS": "uwlpd rel",
                                 "COMP_CWORD": "rel" if shell == "fish" else "1"})
    assert "release" in completions.stdout


@runs(("README.md", 'eval "$(_UWLPD_COMPLETE=bash_source uwlpd)"'),
      ("docs/cli.md", 'eval "$(_UWLPD_COMPLETE=bash_source uwlpd)"'))
@pytest.mark.parametrize("path", ["README.md", "docs/cli.md"])
def test_shell_completion_lines_give_each_shell_its_script(path: str) -> None:
    lines = _completion_lines(find(path, 'eval "$(_UWLPD_COMPLETE=bash_source uwlpd)"').text)
    shells = [shell for shell, _ in lines]
    assert shells == (["bash"] if path == "README.md" else ["bash", "zsh", "fish"])
    for shell in shells:
        _check_completion(shell)


@runs(("README.md", "make demo"))
@pytest.mark.parametrize("target", ["demo", "test"])
def test_make_demo_and_make_test_set_up_and_run_what_the_readme_says(target: str, tmp_path: Path) -> None:
    """``make -n``: the recipe each target runs on a fresh machine (installing is not done here:
    it needs the network; the demo itself is this room's workspace, the tests are this suite)."""
    make = shutil.which("make")
    if make is None:
        pytest.skip("make is not installed")
    lines = [c for c in find("README.md", "make demo").text.splitlines() if c.strip()]
    assert [line.split()[:2] for line in lines] == [["make", "demo"], ["make", "test"]]
    venv = tmp_path / ".venv"  # not there: make shows every step a fresh machine runs
    # run as from a shell: under `make test` (CI) the inherited MAKEFLAGS/MAKELEVEL would add
    # "Entering directory" lines around the plan
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MAKELEVEL", "MFLAGS")}
    plan = subprocess.run([make, "--no-print-directory", "-n", target, f"VENV={venv}"], capture_output=True,
                          text=True, check=True, cwd=Path(__file__).resolve().parents[2], env=env).stdout
    for step in ("bash tools/setup_system.sh", f"-m venv {venv}", "pip install --quiet 'torch==2.13.0'",
                 "pip install --quiet -e '.[models,dask,dev]'"):
        assert step in plan, (step, plan)
    last = {"demo": f"{venv}/bin/uwlpd demo", "test": f"{venv}/bin/python -m pytest -q"}[target]
    assert plan.rstrip().splitlines()[-1] == last, plan
    if target == "test":
        assert "bash tools/setup_system.sh --browser" in plan
