"""Layers point one way (STYLE rule 14): the contracts in pyproject.toml hold.

The contracts are written once, as import-linter contracts in ``pyproject.toml``. Two checks read
them: import-linter itself (``make lint``; it follows indirect chains but does not see modules of
a folder without ``__init__.py``, such as ``uwlpd/ingest/`` today), and the walk below, which
parses every file under ``uwlpd/`` with :mod:`ast` and checks its direct imports.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "uwlpd"
UPPER_ROOMS = {"uwlpd.cli", "uwlpd.training", "uwlpd.viz", "uwlpd.demo"}
"""The rooms above the lower ones; every other room must be a source of ``lower-rooms``."""


def contracts() -> dict[str, dict[str, Any]]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    return {c["id"]: c for c in config["contracts"]}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute (``from uwlpd import viz`` gives ``uwlpd.viz``)."""
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base]) if base else ".".join(anchor)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def inside(module: str, room: str) -> bool:
    """``module`` is ``room`` or below it; ``room`` may end in ``.*`` as in import-linter."""
    room = room.removesuffix(".*")
    return module == room or module.startswith(room + ".")


def modules() -> dict[str, set[str]]:
    return {module_name(p): imported(p) for p in sorted(PACKAGE.rglob("*.py"))}


def test_walk_finds_every_kind_of_import() -> None:
    """The walk is not vacuous: it sees the imports that the contracts are about."""
    found = modules()
    assert "uwlpd.viz.trial" in found["uwlpd.cli.ingest"]
    assert "uwlpd.viz.pr" in found["uwlpd.training.runner"]
    assert "uwlpd.ingest.batch" in found and "uwlpd.viz.calibration" in found["uwlpd.demo"]
    assert "uwlpd.viz.site" in found["uwlpd.cli.release"]


@pytest.mark.parametrize("contract_id", ["lower-rooms", "progress-at-the-bottom", "public-api", "viz-below-cli",
                                         "loaders-below-releases", "site-on-top"])
def test_no_direct_import_breaks_a_contract(contract_id: str) -> None:
    contract = contracts()[contract_id]
    as_packages = contract.get("as_packages", True)
    broken = []
    for module, names in modules().items():
        if not any(inside(module, s) if as_packages else module == s for s in contract["source_modules"]):
            continue
        broken += [f"{module} imports {n}" for n in sorted(names)
                   if any(inside(n, f) for f in contract["forbidden_modules"])]
    assert not broken, f"{contract['name']}:\n" + "\n".join(broken)


def test_every_room_is_placed() -> None:
    """A new room under uwlpd/ must be named in a contract (or be one of the upper rooms)."""
    sources = contracts()["lower-rooms"]["source_modules"]
    rooms = {".".join(module_name(p).split(".")[:2]) for p in PACKAGE.rglob("*.py")} - {"uwlpd"}
    unplaced = {r for r in rooms if r not in UPPER_ROOMS and not any(inside(r, s) for s in sources)}
    # uwlpd.ingest.* names the room's modules, since the room has no __init__.py
    unplaced -= {s.removesuffix(".*") for s in sources}
    assert not unplaced, f"rooms in no layer contract of pyproject.toml: {sorted(unplaced)}"


def test_viz_is_imported_only_from_above() -> None:
    users = {m for m, names in modules().items() if any(inside(n, "uwlpd.viz") for n in names)}
    assert users and all(any(inside(m, r) for r in UPPER_ROOMS) for m in users), sorted(users)


def test_import_linter_contracts_kept() -> None:
    lint = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if lint is None:
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    env = {"PYTHONPATH": str(ROOT), "PATH": str(Path(sys.executable).parent)}
    run = subprocess.run([lint, "pyproject.toml", "--no-cache", "--no-logo"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_only_the_cli_draws_progress_bars() -> None:
    """The library reports progress as events (uwlpd.progress); tqdm is imported under uwlpd.cli only."""
    users = {m for m, names in modules().items() if any(inside(n, "tqdm") for n in names)}
    assert users and all(inside(m, "uwlpd.cli") for m in users), sorted(users)
