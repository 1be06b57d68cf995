"""Thermal radiometry profiles: presets, the text form, bad values named by field, CF values."""

from __future__ import annotations

import numpy as np
import pytest

from uwlpd.errors import MetadataError, NoTemperatureError, RadiometryError
from uwlpd.meta import CENTIKELVIN, PRESETS, RELATIVE, ThermalRadiometry, parse_radiometry, parse_trial_meta

from .test_models import robot


def test_the_default_is_centikelvin() -> None:
    assert ThermalRadiometry() == CENTIKELVIN == PRESETS["centikelvin"]
    assert (CENTIKELVIN.kind, CENTIKELVIN.scale_k_per_count, CENTIKELVIN.offset_k) == ("linear", 0.01, 0.0)
    assert CENTIKELVIN.cf_scale_offset() == (0.01, -273.15)


@pytest.mark.parametrize(("text", "scale", "offset"), [
    ("centikelvin", 0.01, 0.0),
    ("decikelvin", 0.1, 0.0),
    ("Optris-ROS", 0.1, 173.15),  # deg C = (counts - 1000) / 10  =>  K = 0.1 counts + 173.15
    ("linear:0.04,0", 0.04, 0.0),
    ("linear:0.04", 0.04, 0.0),
    (" linear: 2 , -10.5 ", 2.0, -10.5),
])
def test_linear_profiles_from_text(text: str, scale: float, offset: float) -> None:
    profile = parse_radiometry(text)
    assert (profile.kind, profile.scale_k_per_count, profile.offset_k) == ("linear", scale, offset)
    assert parse_radiometry(profile.as_text()) == profile


def test_relative_has_no_scale() -> None:
    assert parse_radiometry("relative") == RELATIVE == ThermalRadiometry(kind="relative")
    assert (RELATIVE.scale_k_per_count, RELATIVE.offset_k, RELATIVE.has_temperature) == (None, None, False)
    assert RELATIVE.as_text() == "relative"
    with pytest.raises(NoTemperatureError):
        RELATIVE.cf_scale_offset()
    with pytest.raises(NoTemperatureError):
        RELATIVE.celsius(np.zeros(3, np.uint16))


def test_celsius_by_hand() -> None:
    counts = np.array([0, 2731, 3000], np.uint16)
    # 0.1 K/count: 0 -> 0 K = -273.15 C; 2731 -> 273.1 K = -0.05 C; 3000 -> 300 K = 26.85 C
    np.testing.assert_allclose(PRESETS["decikelvin"].celsius(counts), [-273.15, -0.05, 26.85], atol=1e-4)
    # optris-ros: (counts - 1000) / 10 deg C: 2731 -> 173.1 C, 3000 -> 200 C
    np.testing.assert_allclose(PRESETS["optris-ros"].celsius(counts), [-100.0, 173.1, 200.0], atol=1e-4)
    assert PRESETS["optris-ros"].cf_scale_offset() == (0.1, -100.0)


def test_cf_round_trip() -> None:
    for profile in (CENTIKELVIN, PRESETS["decikelvin"], PRESETS["optris-ros"], parse_radiometry("linear:0.04,5")):
        assert ThermalRadiometry.from_cf(*profile.cf_scale_offset()) == profile


@pytest.mark.parametrize(("text", "field", "why"), [
    ("linear:0,0", "scale_k_per_count", "greater than 0"),
    ("linear:-0.01,0", "scale_k_per_count", "greater than 0"),
    ("linear:abc,0", "scale_k_per_count", "'abc' is not a number"),
    ("linear:0.01,zero", "offset_k", "'zero' is not a number"),
    ("linear:nan,0", "scale_k_per_count", "finite"),
    ("linear:0.01,inf", "offset_k", "finite"),
])
def test_bad_values_name_the_field(text: str, field: str, why: str) -> None:
    with pytest.raises(RadiometryError) as err:
        parse_radiometry(text, where="--thermal-radiometry")
    message = str(err.value)
    assert "--thermal-radiometry" in message and field in message and why in message
    assert isinstance(err.value, MetadataError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("text", ["kelvin", "linear", "linear:1,2,3", ""])
def test_unknown_text_lists_the_choices(text: str) -> None:
    with pytest.raises(RadiometryError, match=r"centikelvin|linear:SCALE_K_PER_COUNT,OFFSET_K"):
        parse_radiometry(text)


def test_in_trial_meta() -> None:
    assert parse_trial_meta(robot()).thermal_radiometry is None  # not recorded: the array's attrs say
    meta = parse_trial_meta({**robot(), "thermal_radiometry": {"scale_k_per_count": 0.1}})
    assert meta.thermal_radiometry == PRESETS["decikelvin"]
    meta = parse_trial_meta({**robot(), "thermal_radiometry": {"kind": "relative"}})
    assert meta.thermal_radiometry == RELATIVE
    assert parse_trial_meta(meta.model_dump(mode="json")) == meta


@pytest.mark.parametrize(("value", "field", "why"), [
    ({"kind": "relative", "scale_k_per_count": 0.01}, "thermal_radiometry.scale_k_per_count", "no temperature scale"),
    ({"kind": "linear", "offset_k": None}, "thermal_radiometry.offset_k", "needs a number"),
    ({"scale_k_per_count": -1}, "thermal_radiometry.scale_k_per_count", "greater than 0"),
    ({"kind": "absolute"}, "thermal_radiometry.kind", "'linear' or 'relative'"),
    ({"scale": 0.01}, "thermal_radiometry.scale", "unknown field"),
])
def test_bad_profile_in_trial_meta_names_the_field(value: dict[str, object], field: str, why: str) -> None:
    with pytest.raises(MetadataError) as err:
        parse_trial_meta({**robot(), "thermal_radiometry": value})
    assert field in str(err.value) and why in str(err.value)
