"""Croissant 1.0 JSON-LD (``croissant.json``) of a release, with the Responsible-AI fields.

The trial record set reads ``trials.csv`` (one row per trial, its variables and metadata), so
any Croissant loader lists the trials; the dataset store is a FileSet whose per-file sha256
are in ``manifest.json``. The RAI fields describe the data collection and the automatic
thermal labelling with the parameters the trials record.
"""

from __future__ import annotations

import json
from typing import Any

from uwlpd.release.manifest import CARD_NAME, TRIALS_TABLE_NAME, FileEntry
from uwlpd.release.summary import (
    LABELLING,
    LIMITATIONS,
    USE_CASES,
    ReleaseSummary,
    data_collection,
    table_columns,
)
from uwlpd.store.catalog import Scalar

CONFORMS_TO = "http://mlcommons.org/croissant/1.0"

CONTEXT: dict[str, Any] = {
    "@language": "en",
    "@vocab": "https://schema.org/",
    "citeAs": "cr:citeAs",
    "column": "cr:column",
    "conformsTo": "dct:conformsTo",
    "cr": "http://mlcommons.org/croissant/",
    "rai": "http://mlcommons.org/croissant/RAI/",
    "data": {"@id": "cr:data", "@type": "@json"},
    "dataType": {"@id": "cr:dataType", "@type": "@vocab"},
    "dct": "http://purl.org/dc/terms/",
    "equivalentProperty": "cr:equivalentProperty",
    "examples": {"@id": "cr:examples", "@type": "@json"},
    "extract": "cr:extract",
    "field": "cr:field",
    "fileProperty": "cr:fileProperty",
    "fileObject": "cr:fileObject",
    "fileSet": "cr:fileSet",
    "format": "cr:format",
    "includes": "cr:includes",
    "isLiveDataset": "cr:isLiveDataset",
    "jsonPath": "cr:jsonPath",
    "key": "cr:key",
    "md5": "cr:md5",
    "parentField": "cr:parentField",
    "path": "cr:path",
    "recordSet": "cr:recordSet",
    "references": "cr:references",
    "regex": "cr:regex",
    "repeated": "cr:repeated",
    "replace": "cr:replace",
    "samplingRate": "cr:samplingRate",
    "sc": "https://schema.org/",
    "separator": "cr:separator",
    "source": "cr:source",
    "subField": "cr:subField",
    "transform": "cr:transform",
}
"""The standard Croissant 1.0 ``@context``."""

STORE_FILESET = "store-files"


def render_croissant(summary: ReleaseSummary, files: dict[str, FileEntry]) -> dict[str, Any]:
    """The Croissant document of a release.

    Args:
        summary: facts about the release.
        files: sha256 and size of ``trials.csv`` and ``README.md`` (the FileObjects).
    """
    info = summary.info
    doc: dict[str, Any] = {
        "@context": CONTEXT,
        "@type": "sc:Dataset",
        "name": info.name,
        "description": info.description or f"UW Liquid Pouring Dataset release {info.version}.",
        "conformsTo": CONFORMS_TO,
        "version": info.version,
        "license": _license_url(info.license),
        "url": info.homepage or "https://example.invalid/uwlpd",
        "citeAs": info.citation or info.name,
        "datePublished": (info.created or "1970-01-01T00:00:00Z")[:10],
        "creator": [{"@type": "sc:Person", "name": a} for a in info.authors],
        "keywords": ["robotics", "liquid perception", "pouring", "RGB-D", "thermal imaging"],
        "distribution": _distribution(summary, files),
        "recordSet": [_trial_record_set(summary), _splits_record_set(summary)],
    }
    doc.update(_rai(summary))
    if not doc["creator"]:
        del doc["creator"]
    return doc


def croissant_bytes(doc: dict[str, Any]) -> bytes:
    """``croissant.json`` as written (indented UTF-8)."""
    return (json.dumps(doc, indent=1, ensure_ascii=False) + "\n").encode()


def _license_url(spdx: str) -> str:
    return f"https://spdx.org/licenses/{spdx}.html"


def _distribution(summary: ReleaseSummary, files: dict[str, FileEntry]) -> list[dict[str, Any]]:
    objects = [
        _file_object(TRIALS_TABLE_NAME, "text/csv", files[TRIALS_TABLE_NAME],
                     "One row per trial: its id, domain, experimental variables and metadata."),
        _file_object(CARD_NAME, "text/markdown", files[CARD_NAME], "The dataset card."),
    ]
    encoding = "application/x-hdf5" if summary.store_format == "hdf5" else "application/x-zarr"
    includes = summary.store if summary.store_format == "hdf5" else f"{summary.store}/**"
    store = {
        "@type": "cr:FileSet", "@id": STORE_FILESET, "name": STORE_FILESET,
        "description": f"The uwlpd format dataset store ({summary.store_format}); the sha256 of every "
                       "file is in manifest.json.",
        "encodingFormat": encoding, "includes": includes,
    }
    return [*objects, store]


def _file_object(name: str, encoding: str, entry: FileEntry, description: str) -> dict[str, Any]:
    return {
        "@type": "cr:FileObject", "@id": name, "name": name, "description": description,
        "contentUrl": name, "encodingFormat": encoding, "sha256": entry.sha256,
        "contentSize": f"{entry.size} B",
    }


def _data_type(values: list[Scalar]) -> str:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return "sc:Boolean"
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "sc:Integer"
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "sc:Float"
    return "sc:Text"


def _trial_record_set(summary: ReleaseSummary) -> dict[str, Any]:
    fields = []
    for column in table_columns(summary.rows):
        fields.append({
            "@type": "cr:Field", "@id": f"trials/{column}", "name": column,
            "description": f"Catalog field {column!r} of the trial.",
            "dataType": _data_type([r.get(column) for r in summary.rows]),
            "source": {"fileObject": {"@id": TRIALS_TABLE_NAME}, "extract": {"column": column}},
        })
    return {
        "@type": "cr:RecordSet", "@id": "trials", "name": "trials",
        "description": f"One record per trial; its frames are the group trials/<trial_id> of the store "
                       f"{summary.store} (color, depth, thermal, labels/*).",
        "key": {"@id": "trials/trial_id"}, "field": fields,
    }


def _splits_record_set(summary: ReleaseSummary) -> dict[str, Any]:
    columns = {"name": "sc:Text", "query": "sc:Text", "trials": "sc:Integer"}
    fields = [{"@type": "cr:Field", "@id": f"splits/{c}", "name": c, "dataType": t}
              for c, t in columns.items()]
    data = [{"splits/name": n, "splits/query": s.query, "splits/trials": s.trials}
            for n, s in summary.splits.items()]
    return {
        "@type": "cr:RecordSet", "@id": "splits", "name": "splits",
        "description": "Named subsets of the trials: queries over trials.csv (uwlpd query language).",
        "key": {"@id": "splits/name"}, "field": fields, "data": data,
    }


def _rai(summary: ReleaseSummary) -> dict[str, Any]:
    parameters = "; ".join(
        f"{k} = {', '.join(str(v) for v in vs)}" for k, vs in sorted(summary.labelling.items())
    )
    tools = ["uwlpd ground-truth pipeline (thermal registration, normalization, threshold, table "
             "removal with Open3D RANSAC plane fit and DBSCAN, depth filter)"]
    if summary.steps:
        tools.append("steps: " + ", ".join(summary.steps))
    return {
        "rai:dataCollection": data_collection(summary.rows),
        "rai:dataCollectionType": ["Experiments", "Simulation"],
        "rai:dataAnnotationProtocol": [LABELLING],
        "rai:dataAnnotationPlatform": ["Automatic (thermal camera); no human annotators"],
        "rai:annotationsPerItem": "One automatic label mask per frame.",
        "rai:machineAnnotationTools": tools,
        "rai:dataPreprocessingProtocol": [
            "Streams synchronized on the color clock; depth registered to color; thermal kept in its own "
            "pixels with the affine calibration stored per trial.",
            "Ground-truth parameters used: " + (parameters or "not recorded by these trials") + ".",
        ],
        "rai:dataUseCases": USE_CASES,
        "rai:dataLimitations": LIMITATIONS,
        "rai:dataBiases": ["One laboratory, water only, a fixed set of containers and camera poses."],
        "rai:personalSensitiveInformation": [
            "Robot trials with moderate or high motion may show people moving in the background; no "
            "names or other personal data are recorded."
        ],
    }
