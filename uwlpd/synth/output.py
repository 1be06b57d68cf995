"""Atomic output directories: built under ``.<name>.partial`` and renamed when complete."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from uwlpd.errors import SynthOutputExistsError


@contextmanager
def building_dir(out_dir: Path, name: str, overwrite: bool) -> Iterator[Path]:
    """Yield a fresh temporary directory that becomes ``out_dir / name`` when the block succeeds.

    On an error the temporary directory is removed and ``out_dir / name`` is left as it was.

    Raises:
        SynthOutputExistsError: ``out_dir / name`` exists and ``overwrite`` is false.
    """
    final = out_dir / name
    if final.exists() and not overwrite:
        raise SynthOutputExistsError(
            f"{final} already exists; pass --overwrite (overwrite=True) to replace it"
        )
    tmp = out_dir / f".{name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
