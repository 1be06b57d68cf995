"""Croissant 1.0 JSON-LD (``croissant.json``) of a release, with the Responsible-AI fields.

Three record sets read the release's Parquet tables, typed from their columns (``sc:Integer``,
``sc:Float``, ``sc:Boolean``, ``sc:Text``): ``trials`` (``trials.parquet``, one row per trial, its
variables and metadata), ``frames`` (``frames.parquet``, one row per frame) and ``split_trials``
(``splits.parquet``, the trials of each split); ``splits`` holds each split's query inline. So any
Croissant loader lists trials and frames. The dataset store is a FileSet whose per-file sha256
are in ``manifest.json``. The RAI fields describe the data collection and the automatic
thermal labelling with the parameters the trials record.
"""

from __future__ import annotations

import json
from typing import Any

from uwlpd.release.manifest import (
    CARD_NAME,
    FRAMES_TABLE_NAME,
    SPLITS_TABLE_NAME,
    TRIALS_PARQUET_NAME,
    TRIALS_TABLE_NAME,
    FileEntry,
)
from uwlpd.release.summary import (
    LABELLING,
    LIMITATIONS,
    USE_CASES,
    ReleaseSummary,
    data_collection,
    table_columns,
)
from uwlpd.store.frame_table import FRAME_FIELDS
from uwlpd.store.tables import ColumnType, column_type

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
PARQUET = "application/x-parquet"

DATA_TYPES: dict[ColumnType, str] = {"bool": "sc:Boolean", "int": "sc:Integer", "float": "sc:Float",
                                     "str": "sc:Text"}
"""Croissant data type of each table column type."""

FRAME_FIELD_TEXT = {
    "frame": "Number of the frame in its trial (0-based).",
    "time_ns": "Color timestamp of the frame, ns.",
    "liquid_px": "Liquid pixels in the frame's label.",
    "valid_px": "Pixels the thermal camera sees (labels/valid); null where the trial has no valid mask.",
    "onset": "Whether the frame is at or after the trial's liquid onset.",
    "depth_residual_ns": "Depth timestamp minus color timestamp, ns; null without depth.",
    "thermal_residual_ns": "Thermal timestamp minus color timestamp, ns; null without thermal.",
    "dropped_before": "Whether a frame was dropped just before this one.",
    "dropped_after": "Whether a frame was dropped just after this one.",
}


def render_croissant(summary: ReleaseSummary, files: dict[str, FileEntry]) -> dict[str, Any]:
    """The Croissant document of a release.

    Args:
        summary: facts about the release.
        files: sha256 and size of the tables and ``README.md`` (the FileObjects).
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
        "recordSet": [_trial_record_set(summary), _frame_record_set(), _splits_record_set(summary),
                      _split_trials_record_set()],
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
        _file_object(TRIALS_PARQUET_NAME, PARQUET, files[TRIALS_PARQUET_NAME],
                     "The trial table of trials.csv as typed Parquet (nulls for missing fields)."),
        _file_object(FRAMES_TABLE_NAME, PARQUET, files[FRAMES_TABLE_NAME],
                     "One row per frame: trial_id, frame number and the frame index fields."),
        _file_object(SPLITS_TABLE_NAME, PARQUET, files[SPLITS_TABLE_NAME],
                     "One row per trial of each split: split name and trial_id."),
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


def _field(record_set: str, name: str, data_type: str, description: str, source: str) -> dict[str, Any]:
    return {
        "@type": "cr:Field", "@id": f"{record_set}/{name}", "name": name, "description": description,
        "dataType": data_type, "source": {"fileObject": {"@id": source}, "extract": {"column": name}},
    }


def _trial_record_set(summary: ReleaseSummary) -> dict[str, Any]:
    types = summary.types or {c: column_type([r.get(c) for r in summary.rows]) for c in table_columns(summary.rows)}
    fields = [_field("trials", column, DATA_TYPES[kind], f"Catalog field {column!r} of the trial.",
                     TRIALS_PARQUET_NAME) for column, kind in types.items()]
    return {
        "@type": "cr:RecordSet", "@id": "trials", "name": "trials",
        "description": f"One record per trial; its frames are the group trials/<trial_id> of the store "
                       f"{summary.store} (color, depth, thermal, labels/*).",
        "key": {"@id": "trials/trial_id"}, "field": fields,
    }


def _frame_record_set() -> dict[str, Any]:
    trial = _field("frames", "trial_id", "sc:Text", "The frame's trial.", FRAMES_TABLE_NAME)
    trial["references"] = {"field": {"@id": "trials/trial_id"}}
    fields = [trial] + [_field("frames", name, DATA_TYPES[kind], FRAME_FIELD_TEXT[name], FRAMES_TABLE_NAME)
                        for name, kind in FRAME_FIELDS.items()]
    return {
        "@type": "cr:RecordSet", "@id": "frames", "name": "frames",
        "description": "One record per frame, in catalog order: the frame index (liquid and valid pixel "
                       "counts, onset, sync residuals, dropped neighbours); its images are frame `frame` of "
                       "the arrays of trials/<trial_id>.",
        "key": [{"@id": "frames/trial_id"}, {"@id": "frames/frame"}], "field": fields,
    }


def _split_trials_record_set() -> dict[str, Any]:
    split = _field("split_trials", "split", "sc:Text", "Name of the split.", SPLITS_TABLE_NAME)
    split["references"] = {"field": {"@id": "splits/name"}}
    trial = _field("split_trials", "trial_id", "sc:Text", "A trial of the split.", SPLITS_TABLE_NAME)
    trial["references"] = {"field": {"@id": "trials/trial_id"}}
    return {
        "@type": "cr:RecordSet", "@id": "split_trials", "name": "split_trials",
        "description": "The trials each split selects in this release (its query resolved).",
        "key": [{"@id": "split_trials/split"}, {"@id": "split_trials/trial_id"}], "field": [split, trial],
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
