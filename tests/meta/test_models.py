"""Metadata models are strict: unknown values and fields are rejected with a clear message."""

from __future__ import annotations

from typing import Any

import pytest

from uwlpd.errors import InvalidTrialIdError, MetadataError
from uwlpd.meta import DatasetInfo, RobotTrialMeta, SimTrialMeta, parse_trial_meta, validate_model
from uwlpd.meta.calibration import CalibrationMeta


def robot(**variables: Any) -> dict[str, Any]:
    base = {"arm": "left", "source": "mug", "target": "bowl", "fill": 60, "trajectory": "hold",
            "motion": "minimal", "collection": "new"}
    return {"trial_id": "t-1", "domain": "robot", "variables": {**base, **variables}}


def sim(**variables: Any) -> dict[str, Any]:
    base = {"source": "cup", "target": "dog_dish", "fill": 30, "trajectory": "dump", "scene": 10,
            "camera_azimuth": "N", "background_rotation": "NW", "camera_height": "low",
            "camera_distance": "far", "target_texture": 5, "source_texture": 6, "reflectivity": 0.2,
            "index_of_refraction": 1.33}
    return {"trial_id": "s-1", "domain": "sim", "variables": {**base, **variables}}


def test_valid_robot_and_sim() -> None:
    assert isinstance(parse_trial_meta(robot()), RobotTrialMeta)
    meta = parse_trial_meta(sim())
    assert isinstance(meta, SimTrialMeta) and meta.variables.liquid_rendered is True


def test_unknown_value_names_field_and_allowed_values() -> None:
    with pytest.raises(MetadataError) as err:
        parse_trial_meta(robot(source="teapot"))
    text = str(err.value)
    assert "variables.source" in text and "'teapot'" in text
    assert "allowed: 'cup', 'bottle', 'mug'" in text


def test_fill_must_be_in_vocabulary_and_an_int() -> None:
    with pytest.raises(MetadataError, match=r"fill.*45.*allowed: 0, 30, 60, 90"):
        parse_trial_meta(robot(fill=45))
    with pytest.raises(MetadataError, match="fill"):
        parse_trial_meta(robot(fill="60"))
    with pytest.raises(MetadataError, match="fill"):
        parse_trial_meta(robot(fill=True))


def test_extra_field_rejected() -> None:
    data = robot()
    data["variables"]["colour"] = "red"
    data["operator"] = "bob"
    with pytest.raises(MetadataError) as err:
        parse_trial_meta(data)
    assert "variables.colour: unknown field" in str(err.value)
    assert "operator: unknown field" in str(err.value)


def test_domain_picks_variant() -> None:
    with pytest.raises(MetadataError, match="domain"):
        parse_trial_meta({**robot(), "domain": "cartoon"})
    with pytest.raises(MetadataError, match="scene"):
        parse_trial_meta({**robot(), "domain": "sim"})


def test_prior_only_fields() -> None:
    assert parse_trial_meta(robot(collection="prior", target_ml=150.0, initial_ml=300.0))
    with pytest.raises(MetadataError, match="only for collection 'prior'"):
        parse_trial_meta(robot(collection="new", target_ml=150.0))


def test_vocabulary_extension() -> None:
    with pytest.raises(MetadataError):
        parse_trial_meta(robot(target="green_bowl"))
    meta = parse_trial_meta(robot(target="green_bowl"), {"target": ["green_bowl"]})
    assert meta.variables.target == "green_bowl"
    with pytest.raises(MetadataError, match="unknown variable 'colour'"):
        validate_model(DatasetInfo, {"name": "x", "vocabulary": {"colour": ["red"]}}, "DatasetInfo")


@pytest.mark.parametrize("trial_id", ["../x", ".hidden", "a/b", "a b", "", "x" * 129, "é"])
def test_bad_trial_ids(trial_id: str) -> None:
    with pytest.raises(InvalidTrialIdError):
        parse_trial_meta({**robot(), "trial_id": trial_id})


def test_render_ranges() -> None:
    with pytest.raises(MetadataError, match="target_texture"):
        parse_trial_meta(sim(target_texture=8))
    with pytest.raises(MetadataError, match=r"camera_azimuth.*'UP'"):
        parse_trial_meta(sim(camera_azimuth="UP"))


def test_dataset_info_semver() -> None:
    assert validate_model(DatasetInfo, {"name": "x", "version": "1.2.3-rc.1"}, "info").version == "1.2.3-rc.1"
    with pytest.raises(MetadataError, match="version"):
        validate_model(DatasetInfo, {"name": "x", "version": "1.2"}, "DatasetInfo")


def test_calibration_shape_checks() -> None:
    good = {"calibration_id": "c", "affine": [[1, 0, 0], [0, 1, 0]], "rmse_px": 0.1,
            "color_size": [640, 480], "thermal_size": [640, 512]}
    assert validate_model(CalibrationMeta, good, "CalibrationMeta").affine[0][0] == 1
    with pytest.raises(MetadataError, match="affine"):
        validate_model(CalibrationMeta, {**good, "affine": [[1, 0], [0, 1]]}, "CalibrationMeta")


def test_json_round_trip() -> None:
    meta = parse_trial_meta(robot(collection="prior", target_ml=1.5, initial_ml=2.0))
    assert parse_trial_meta(meta.model_dump(mode="json")) == meta
