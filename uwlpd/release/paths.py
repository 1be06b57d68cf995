"""Path rules of a release: plain files only, relative paths that stay inside the release.

A release (and the dataset it is built from) holds regular files and directories only. A
symbolic link, a device or a FIFO is refused wherever a release is built, verified or
published, so that no command reads or uploads something outside the release. Every path a
manifest names (``store``, the keys of ``files``) is relative, uses ``/``, and has no empty,
``.`` or ``..`` component.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator

from uwlpd.errors import ReleasePathError


def relpath_problem(relpath: str) -> str | None:
    """Why ``relpath`` is not a safe path inside a release, or ``None`` when it is.

    >>> relpath_problem("dataset.zarr/zarr.json") is None
    True
    >>> relpath_problem("../../other.zarr")
    "'..' leaves the release"
    """
    if not isinstance(relpath, str) or not relpath:
        return "empty path"
    if "\\" in relpath or "\0" in relpath:
        return "backslashes and NUL are not allowed"
    if relpath.startswith("/") or (len(relpath) > 1 and relpath[1] == ":"):
        return "absolute paths are not allowed"
    for part in relpath.split("/"):
        if part == "..":
            return "'..' leaves the release"
        if part in ("", "."):
            return "empty and '.' components are not allowed"
    return None


def check_relpath(relpath: str) -> str:
    """Return ``relpath`` if it is a safe relative path inside a release.

    Raises:
        ReleasePathError: absolute, ``..``, empty components, backslashes.
    """
    problem = relpath_problem(relpath)
    if problem is not None:
        raise ReleasePathError(f"{relpath!r} is not a relative path inside the release: {problem}")
    return relpath


def file_kind(mode: int) -> str | None:
    """Why an entry of this ``st_mode`` is refused in a release, or ``None`` for a regular file."""
    if stat.S_ISLNK(mode):
        return "symbolic link, never followed"
    if not stat.S_ISREG(mode):
        return "not a regular file"
    return None


def walk_local(base: str) -> Iterator[tuple[str, int | str]]:
    """Every entry below the directory ``base``: ``(relpath, size in bytes)`` for regular files,
    ``(relpath, why)`` for anything refused (symbolic links, to files or directories, FIFOs,
    devices, sockets). Symbolic links are never followed."""
    for directory, dirs, files in os.walk(base, followlinks=False):
        for name in sorted(dirs):
            full = os.path.join(directory, name)
            if os.path.islink(full):
                dirs.remove(name)
                yield _rel(full, base), "symbolic link, never followed"
        for name in files:
            full = os.path.join(directory, name)
            info = os.lstat(full)
            why = file_kind(info.st_mode)
            rel = _rel(full, base)
            problem = relpath_problem(rel)
            yield rel, why or (f"unsafe name: {problem}" if problem else info.st_size)


def _rel(full: str, base: str) -> str:
    return os.path.relpath(full, base).replace(os.sep, "/")


def check_regular_file(base: str, relpath: str) -> str:
    """The local path of ``relpath`` below ``base``, checked to be a regular file reached
    without any symbolic link (each component is checked with ``lstat``).

    Raises:
        ReleasePathError: an unsafe ``relpath``, or a link or special file on the way.
    """
    check_relpath(relpath)
    path = base
    parts = relpath.split("/")
    for index, part in enumerate(parts):
        path = os.path.join(path, part)
        mode = os.lstat(path).st_mode
        last = index == len(parts) - 1
        why = file_kind(mode) if last else ("symbolic link, never followed" if stat.S_ISLNK(mode) else None)
        if why is not None:
            raise ReleasePathError(f"{path}: {why}; a release holds regular files only")
    return path


def refuse_unsafe(root: str, unsafe: dict[str, str]) -> None:
    """Raise :class:`ReleasePathError` naming the entries of ``unsafe`` (relpath -> why), if any."""
    if unsafe:
        items = sorted(unsafe.items())
        shown = "; ".join(f"{p}: {why}" for p, why in items[:5]) + (" ..." if len(items) > 5 else "")
        raise ReleasePathError(f"{root} holds entries a release may not hold ({shown}); remove or replace "
                               "them with regular files")


def inside(base: str, relpath: str) -> str:
    """The local path of ``relpath`` below ``base``, after checking that, with every link
    resolved, it stays inside ``base``.

    Raises:
        ReleasePathError: ``relpath`` is unsafe or resolves outside ``base``.
    """
    check_relpath(relpath)
    path = os.path.join(base, *relpath.split("/"))
    real_base, real = os.path.realpath(base), os.path.realpath(path)
    if os.path.commonpath([real_base, real]) != real_base:
        raise ReleasePathError(f"{path} resolves to {real}, outside the release {base}")
    return path
