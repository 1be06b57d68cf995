"""Opening a store as a dataset: backend by format, format version checked on every open."""

from __future__ import annotations

from uwlpd.errors import ColorCodecError, MetadataError, NotADatasetError
from uwlpd.meta.base import drop_unknown, validate_model
from uwlpd.meta.color_codec import LOSSLESS, ColorCodec, parse_color_codec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.version import check_format_version, is_newer_minor, parse_format_version
from uwlpd.store import layout
from uwlpd.store.backend import Backend, JSONDict, backend_class, detect_format
from uwlpd.store.remote import storage_access, storage_error


def open_backend(url: str, *, read_only: bool = True, format: str | None = None,
                 storage_options: JSONDict | None = None) -> Backend:
    """Open the store at ``url`` and check that it is a dataset this uwlpd can read.

    ``storage_options``: of the store's fsspec file system (:mod:`uwlpd.store.remote`).

    Raises:
        StorageAccessError: the store refused access or could not be reached.
        DatasetNotFoundError: nothing at ``url``.
        NotADatasetError: a store without the ``uwlpd_format`` attribute.
        FormatVersionError: a format major this uwlpd does not read.
    """
    with storage_access(url):
        backend = backend_class(format or detect_format(url)).open(url, read_only=read_only,
                                                                   storage_options=storage_options)
    try:
        attrs = backend.root_attrs()
        if layout.FORMAT_ATTR not in attrs:
            raise NotADatasetError(
                f"{url} is a {backend.name} store but not a uwlpd dataset: its root has no "
                f"{layout.FORMAT_ATTR!r} attribute"
            )
        check_format_version(attrs[layout.FORMAT_ATTR], url)
    except BaseException as exc:
        backend.close()
        typed = storage_error(exc, url)
        if typed is not None:
            raise typed from exc
        raise
    return backend


def format_version(backend: Backend) -> tuple[int, int]:
    """The ``(major, minor)`` format version of an opened dataset."""
    return parse_format_version(backend.root_attrs()[layout.FORMAT_ATTR], backend.url)


def read_info(backend: Backend) -> DatasetInfo:
    """The dataset's :class:`DatasetInfo` from the root ``dataset`` attribute."""
    attrs = backend.root_attrs()
    if layout.INFO_ATTR not in attrs:
        raise MetadataError(f"{backend.url}: root attribute {layout.INFO_ATTR!r} (DatasetInfo) is missing")
    data = attrs[layout.INFO_ATTR]
    if is_newer_minor(format_version(backend)):
        data = drop_unknown(DatasetInfo, data)
    info: DatasetInfo = validate_model(DatasetInfo, data, f"DatasetInfo of {backend.url}")
    return info


def read_color_codec(backend: Backend) -> ColorCodec:
    """The dataset's color codec (root ``color_codec``, format 1.4); ``lossless`` where absent.

    Raises:
        ColorCodecError: the attribute is not a codec spec.
    """
    value = backend.root_attrs().get(layout.COLOR_CODEC_ATTR)
    if value is None:
        return LOSSLESS
    if not isinstance(value, str):
        raise ColorCodecError(f"{backend.url}: root attribute {layout.COLOR_CODEC_ATTR!r} is {value!r}, not a "
                              "codec spec such as 'jpeg:95'")
    try:
        return parse_color_codec(value)
    except ColorCodecError as exc:
        raise ColorCodecError(f"{backend.url}: root attribute {layout.COLOR_CODEC_ATTR!r}: {exc}") from None


def check_color_codec(codec: ColorCodec, format: str, where: str) -> None:
    """Refuse a color codec the dataset's format cannot hold (HDF5: lossless only; see docs/format.md).

    Raises:
        ColorCodecError: naming the option to use instead.
    """
    if codec.kind != "lossless" and format == "hdf5":
        from uwlpd.store.hdf5_backend import hdf5_color_codec_error

        raise hdf5_color_codec_error(str(codec), where)
