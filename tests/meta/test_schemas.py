"""The committed JSON Schemas are exactly what the models generate."""

from __future__ import annotations

import json
from pathlib import Path

from uwlpd.meta.schema import schema_texts, stale_schemas

SCHEMAS = Path(__file__).resolve().parents[2] / "schemas"


def test_committed_schemas_are_current() -> None:
    assert stale_schemas(str(SCHEMAS)) == [], "schemas/ drifted from the models: run `make schemas`"


def test_drift_is_detected(tmp_path: Path) -> None:
    for name, text in schema_texts().items():
        (tmp_path / name).write_text(text)
    assert stale_schemas(str(tmp_path)) == []
    path = tmp_path / "trial-meta.schema.json"
    schema = json.loads(path.read_text())
    schema["title"] = "changed"
    path.write_text(json.dumps(schema))
    assert stale_schemas(str(tmp_path)) == [str(path)]


def test_schema_lists_vocabulary() -> None:
    schema = json.loads(schema_texts()["trial-meta.schema.json"])
    source = schema["$defs"]["RobotVariables"]["properties"]["source"]
    assert source["x-vocabulary"] == ["cup", "bottle", "mug"]
    assert schema["$defs"]["RobotVariables"]["additionalProperties"] is False
