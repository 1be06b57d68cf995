"""Storage options of remote datasets, and store failures as a typed error naming the URL.

``storage_options`` are the keyword arguments of the dataset's fsspec file system
(``endpoint_url``, ``key``, ``secret``, ``profile``, ``anon``, ...). They are credentials: they
travel with the work (to local worker processes and Dask workers) but are never logged, printed
or written into a dataset, a manifest or provenance. ``None`` or ``{}``: the file system's own
defaults (for S3: the ``AWS_*`` environment, ``~/.aws``, an instance role).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from typing import Any

from uwlpd.errors import StorageAccessError, UwlpdError

StorageOptions = Mapping[str, Any]

STORE_LIBRARIES = frozenset({"botocore", "aiobotocore", "s3fs", "gcsfs", "adlfs", "aiohttp", "google"})
"""Libraries whose exceptions mean the store refused access or could not be reached."""


def options_dict(storage_options: StorageOptions | None) -> dict[str, Any]:
    """A plain dict copy of ``storage_options`` (``{}`` for ``None``)."""
    return dict(storage_options or {})


def url_to_fs(url: str, storage_options: StorageOptions | None = None) -> tuple[Any, str]:
    """The fsspec file system and path of ``url``, made with ``storage_options``.

    fsspec keeps one file system per set of options and caches its listings: the cache is
    dropped here, so what other processes (workers) wrote since is seen."""
    import fsspec.core

    with storage_access(url):
        fs, path = fsspec.core.url_to_fs(url, **options_dict(storage_options))
        fs.invalidate_cache()
    return fs, str(path)


def storage_error(exc: BaseException, url: str) -> StorageAccessError | None:
    """:class:`StorageAccessError` naming ``url`` for a store failure ``exc``; ``None`` for
    anything else (uwlpd's own errors, a missing file, a bug)."""
    if isinstance(exc, UwlpdError) or not isinstance(exc, Exception):
        return None
    library = type(exc).__module__.split(".")[0] in STORE_LIBRARIES
    if not (library or isinstance(exc, (PermissionError, ConnectionError))):
        return None
    if "://" not in url or url.startswith("file://"):
        return StorageAccessError(f"cannot access {url}: {type(exc).__name__}: {exc}")
    hint = ("pass the store's credentials and endpoint as storage options (--storage-option KEY=VALUE, "
            "e.g. key=..., secret=..., endpoint_url=...) or set them in the environment of every process "
            "that reads or writes it, Dask workers included")
    return StorageAccessError(f"cannot access {url}: {type(exc).__name__}: {exc}; {hint}")


@contextlib.contextmanager
def storage_access(url: str | os.PathLike[str]) -> Iterator[None]:
    """Re-raise store failures inside the block as :class:`StorageAccessError` naming ``url``."""
    try:
        yield
    except Exception as exc:
        typed = storage_error(exc, os.fspath(url))
        if typed is None:
            raise
        raise typed from exc
