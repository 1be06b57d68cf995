"""Trial metadata: experimental variables, provenance and quality (DESIGN.md, TrialMeta)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter, ValidationError, ValidationInfo, field_validator, model_validator

from uwlpd.errors import MetadataError
from uwlpd.meta.base import StrictModel, check_id, format_validation_error, vocabulary_from
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.meta.vocab import ROBOT_VOCABULARY, SIM_VOCABULARY, allowed_values, check_value

Scalar = str | int | float | bool | None


def _vocab_extra(base: dict[str, tuple[str | int, ...]], field: str) -> dict[str, Any]:
    return {"x-vocabulary": list(base[field]), "x-vocabulary-extensible": True}


def _robot(field: str, description: str) -> Any:
    return Field(description=description, json_schema_extra=_vocab_extra(ROBOT_VOCABULARY, field))


def _sim(field: str, description: str) -> Any:
    return Field(description=description, json_schema_extra=_vocab_extra(SIM_VOCABULARY, field))


class RobotVariables(StrictModel):
    """Experimental variables of a real robot pouring trial (paper, "Data Collection")."""

    arm: str = _robot("arm", "Arm that poured.")
    source: str = _robot("source", "Source container that is poured from.")
    target: str = _robot("target", "Target container that is poured into.")
    fill: int = _robot("fill", "Initial fill of the source, percent; 0 = empty (negative example).")
    trajectory: str = _robot("trajectory", "Pouring trajectory.")
    motion: str = _robot("motion", "Amount of motion in the scene besides the arm.")
    collection: str = _robot("collection", "Which collection the trial belongs to.")
    target_ml: float | None = Field(None, description="Prior trials: target amount poured, ml.", ge=0)
    initial_ml: float | None = Field(None, description="Prior trials: initial amount in the source, ml.", ge=0)

    @field_validator("arm", "source", "target", "fill", "trajectory", "motion", "collection")
    @classmethod
    def _in_vocabulary(cls, value: str | int, info: ValidationInfo) -> str | int:
        assert info.field_name is not None
        return check_value(info.field_name, value, ROBOT_VOCABULARY, vocabulary_from(info))

    @model_validator(mode="after")
    def _prior_only(self) -> RobotVariables:
        if self.collection != "prior" and (self.target_ml is not None or self.initial_ml is not None):
            raise ValueError("target_ml and initial_ml are recorded only for collection 'prior'")
        return self


class SimVariables(StrictModel):
    """Variables of a simulated pouring sequence, including the render variables."""

    source: str = _sim("source", "Source container.")
    target: str = _sim("target", "Target container.")
    fill: int = _sim("fill", "Initial fill of the source, percent.")
    trajectory: str = _sim("trajectory", "Pouring trajectory.")
    scene: int = Field(description="Scene number of the render.", ge=0)
    camera_azimuth: str = _sim("camera_azimuth", "Camera location around the table, 1 of 8.")
    background_rotation: str = _sim("background_rotation", "Rotation of the background, 1 of 8.")
    camera_height: str = _sim("camera_height", "Camera height.")
    camera_distance: str = _sim("camera_distance", "Camera distance from the table.")
    target_texture: int = Field(description="Texture of the target container, 1-7.", ge=1, le=7)
    source_texture: int = Field(description="Texture of the source container, 1-7.", ge=1, le=7)
    activity_video: int | None = Field(None, description="Background activity video, 1-8.", ge=1, le=8)
    reflectivity: float = Field(description="Liquid reflectivity, 0-1.", ge=0, le=1)
    index_of_refraction: float = Field(description="Liquid index of refraction.", ge=1, le=3)
    liquid_rendered: bool = Field(True, description="Whether the liquid was rendered.")

    @field_validator(
        "source", "target", "fill", "trajectory", "camera_azimuth", "background_rotation",
        "camera_height", "camera_distance",
    )
    @classmethod
    def _in_vocabulary(cls, value: str | int, info: ValidationInfo) -> str | int:
        assert info.field_name is not None
        return check_value(info.field_name, value, SIM_VOCABULARY, vocabulary_from(info))


class CameraModel(StrictModel):
    """Pinhole intrinsics of one camera, pixels."""

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    distortion: list[float] = Field(default_factory=list, description="Plumb-bob coefficients, if any.")


class InputDigest(StrictModel):
    """A file the trial was made from."""

    path: str
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    size_bytes: int = Field(ge=0)


class Provenance(StrictModel):
    """Where a trial came from and how its labels were made."""

    uwlpd_version: str
    created: str = Field(description="ISO 8601 UTC time the trial was written.")
    tool: str = Field("uwlpd", description="Program that produced the trial.")
    inputs: list[InputDigest] = Field(default_factory=list)
    calibration_id: str | None = None
    groundtruth: dict[str, Scalar] = Field(
        default_factory=dict, description="Every ground-truth parameter used, by name, and the thermal "
        "radiometry the counts were read with (thermal_radiometry: 'relative' or 'linear:SCALE_K,OFFSET_K')."
    )
    steps: list[str] = Field(default_factory=list, description="Ground-truth steps applied, in order.")
    color_codec: str | None = Field(
        None, description="How the color array is stored (format 1.4: 'jpeg:95', 'jpegxl:lossless', ...); "
        "absent: lossless. Labels are computed from the decoded recording, never from stored color."
    )


class Quality(StrictModel):
    """Synchronisation and coverage figures of a trial."""

    frames: int = Field(ge=0, description="Frames on the color clock.")
    dropped_color: int = Field(0, ge=0, description="Color frames missing from the recording.")
    unmatched_depth: int = Field(0, ge=0, description="Color frames with no depth frame in tolerance.")
    unmatched_thermal: int = Field(0, ge=0, description="Color frames with no thermal frame in tolerance.")
    max_residual_depth_ns: int = Field(0, ge=0, description="Worst |t_depth - t_color| of a match.")
    max_residual_thermal_ns: int = Field(0, ge=0, description="Worst |t_thermal - t_color| of a match.")
    valid_fraction: float | None = Field(None, ge=0, le=1, description="Pixels the thermal camera sees.")
    onset_frame: int | None = Field(None, ge=0, description="First frame with liquid, if any.")


class _TrialMetaBase(StrictModel):
    trial_id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
    calibration_id: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
    description: str = ""
    synthetic: bool = Field(
        False, description="Made by a generator (`uwlpd synth robot`) rather than recorded: its thermal labels "
        "come from simulated cameras."
    )
    color_camera: CameraModel | None = None
    thermal_camera: CameraModel | None = None
    onset_frame: int | None = Field(
        None, ge=0, description="Liquid onset given by the recording, overriding detection."
    )
    near_m: float | None = Field(
        None, gt=0, description="Depth filter: drop liquid nearer than this, metres (a warm lid)."
    )
    provenance: Provenance | None = None
    quality: Quality | None = None


class RobotTrialMeta(_TrialMetaBase):
    """Metadata of a real robot trial."""

    domain: Literal["robot"] = "robot"
    variables: RobotVariables
    thermal_radiometry: ThermalRadiometry | None = Field(
        None, description="How the thermal counts map to temperature (`uwlpd ingest --thermal-radiometry` "
        "overrides trial.yaml's). Absent: the thermal array's CF attributes say, centikelvin by default "
        "(trials written before profiles were recorded)."
    )


class SimTrialMeta(_TrialMetaBase):
    """Metadata of a simulated sequence."""

    domain: Literal["sim"] = "sim"
    variables: SimVariables


TrialMeta = Annotated[RobotTrialMeta | SimTrialMeta, Field(discriminator="domain")]
"""A trial's metadata: :class:`RobotTrialMeta` or :class:`SimTrialMeta`, told apart by ``domain``."""

_TRIAL_META = TypeAdapter(TrialMeta)


def parse_trial_meta(data: Any, vocabulary: dict[str, list[str | int]] | None = None) -> RobotTrialMeta | SimTrialMeta:
    """Validate a mapping (trial.yaml, trial attrs) as TrialMeta.

    Args:
        data: the mapping; ``domain`` picks the variant.
        vocabulary: a dataset's vocabulary extensions (``DatasetInfo.vocabulary``).

    Raises:
        MetadataError: naming every invalid or unknown field and the allowed values.
    """
    if isinstance(data, (RobotTrialMeta, SimTrialMeta)):
        data = data.model_dump(mode="json")
    where = data.get("trial_id", "?") if isinstance(data, dict) else "?"
    try:
        check_id(str(where)) if isinstance(data, dict) and "trial_id" in data else None
        return _TRIAL_META.validate_python(data, context={"vocabulary": vocabulary or {}})
    except ValidationError as exc:
        raise MetadataError(format_validation_error(exc, f"TrialMeta of trial {where!r}", ("robot", "sim"))) from None


def variable_names(domain: str) -> list[str]:
    """Names of the experimental variables of a domain (``"robot"`` or ``"sim"``)."""
    model = RobotVariables if domain == "robot" else SimVariables
    return list(model.model_fields)


__all__ = [
    "CameraModel", "InputDigest", "Provenance", "Quality", "RobotTrialMeta", "RobotVariables",
    "SimTrialMeta", "SimVariables", "ThermalRadiometry", "TrialMeta", "allowed_values", "parse_trial_meta",
    "variable_names",
]
