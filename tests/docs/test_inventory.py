"""Every fenced block of README.md and docs/*.md is run by a test of this room or marked as
covered elsewhere / not runnable here, and every marker points at something real."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

from tests.docs.markdown import REGISTRY, ROOT, all_blocks, find


def _load_room() -> None:
    """Import every test module of this room, so that each has registered the blocks it runs."""
    for module in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if module.name.startswith("test_"):
            importlib.import_module(f"tests.docs.{module.name}")


def test_every_block_is_run_by_a_test_or_marked() -> None:
    _load_room()
    registered = {}
    for key, tests in REGISTRY.items():
        block = find(*key)  # each key names exactly one block
        registered[(block.path, block.line)] = (block, tests)
    unmarked = [b for b in all_blocks() if b.marker is None]
    assert len(unmarked) > 40
    missing = [str(b) for b in unmarked if (b.path, b.line) not in registered]
    assert not missing, "blocks neither run by tests/docs nor marked:\n" + "\n".join(missing)
    both = [str(b) for b, _ in registered.values() if b.marker is not None]
    assert not both, "blocks run here and also marked (drop one):\n" + "\n".join(both)


def _test_names(path: Path) -> set[str]:
    return set(re.findall(r"^(?:async )?def (test_\w+)", path.read_text(), flags=re.M))


def test_every_marker_names_a_real_test_or_says_why_it_does_not_run() -> None:
    marked = [b for b in all_blocks() if b.marker is not None]
    assert marked
    for block in marked:
        covered = re.fullmatch(r"covered by (.+)", block.marker or "")
        not_run = re.fullmatch(r"not run \((.{10,})\)", block.marker or "")
        assert covered or not_run, f"{block}: unknown marker {block.marker!r}"
        for target in covered[1].split(", ") if covered else ():
            path, _, test = target.partition("::")
            assert (ROOT / path).is_file(), f"{block}: {path} does not exist"
            if test:
                assert test in _test_names(ROOT / path), f"{block}: {path} has no test {test}"
