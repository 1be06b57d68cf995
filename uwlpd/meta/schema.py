"""JSON Schema export of the metadata models (``uwlpd schemas``).

The pydantic models are the single source of truth; ``schemas/*.schema.json`` are generated
from them and committed, and a test fails when the committed files drift from the models.
"""

from __future__ import annotations

import json
import os
from typing import Any

from pydantic import TypeAdapter

from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.trial import Provenance, Quality, TrialMeta
from uwlpd.meta.version import FORMAT_VERSION

SCHEMA_URI = "https://json-schema.org/draft/2020-12/schema"

_MODELS: dict[str, Any] = {
    "dataset-info": DatasetInfo,
    "trial-meta": TrialMeta,
    "calibration-meta": CalibrationMeta,
    "provenance": Provenance,
    "quality": Quality,
}


def schema_texts() -> dict[str, str]:
    """File name -> JSON Schema text of every metadata model."""
    out: dict[str, str] = {}
    for name, model in _MODELS.items():
        schema = TypeAdapter(model).json_schema()
        schema = {"$schema": SCHEMA_URI, "$id": f"uwlpd:format-{FORMAT_VERSION}:{name}",
                  "title": schema.pop("title", name), **schema}
        out[f"{name}.schema.json"] = json.dumps(schema, indent=2, sort_keys=True) + "\n"
    return out


def write_schemas(directory: str) -> list[str]:
    """Write every schema into ``directory``; returns the paths written."""
    os.makedirs(directory, exist_ok=True)
    paths = []
    for filename, text in schema_texts().items():
        path = os.path.join(directory, filename)
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        paths.append(path)
    return paths


def stale_schemas(directory: str) -> list[str]:
    """Schema files in ``directory`` that are missing or differ from the models."""
    stale = []
    for filename, text in schema_texts().items():
        path = os.path.join(directory, filename)
        try:
            with open(path, encoding="utf-8") as fh:
                current = fh.read()
        except FileNotFoundError:
            current = None
        if current != text:
            stale.append(path)
    return stale
