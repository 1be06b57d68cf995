"""Vocabularies of the experimental variables (DESIGN.md, "Experimental variables").

A dataset may extend a vocabulary through ``DatasetInfo.vocabulary``; every value is still
validated against the base vocabulary plus those extensions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

ROBOT_VOCABULARY: dict[str, tuple[str | int, ...]] = {
    "arm": ("left", "right"),
    "source": ("cup", "bottle", "mug"),
    "target": (
        "bowl", "fruit_bowl", "pan", "small_bowl", "tan_mug", "redgray_mug",
        "blue_bowl", "tan_bowl", "gold_mug", "teal_mug",
    ),
    "fill": (0, 30, 60, 90),
    "trajectory": ("partial", "hold", "dump", "controlled"),
    "motion": ("minimal", "moderate", "high"),
    "collection": ("prior", "new", "test"),
}
"""Allowed values of the robot-trial variables."""

UNSEEN_TEST_TARGETS: tuple[str, ...] = ("blue_bowl", "tan_bowl", "gold_mug", "teal_mug")
"""Robot target containers held out for testing (never seen in training)."""

SIM_VOCABULARY: dict[str, tuple[str | int, ...]] = {
    "source": ("cup", "bottle", "mug"),
    "target": ("bowl", "dog_dish", "fruit_bowl"),
    "fill": (30, 60, 90),
    "trajectory": ("partial", "hold", "dump"),
    "camera_azimuth": ("N", "NE", "E", "SE", "S", "SW", "W", "NW"),
    "background_rotation": ("N", "NE", "E", "SE", "S", "SW", "W", "NW"),
    "camera_height": ("high", "low"),
    "camera_distance": ("close", "medium", "far"),
}
"""Allowed values of the simulated-sequence variables."""


def allowed_values(
    field: str,
    base: Mapping[str, Sequence[str | int]],
    extensions: Mapping[str, Sequence[str | int]] | None,
) -> tuple[str | int, ...]:
    """Return the allowed values of ``field``: the base vocabulary plus a dataset's extensions."""
    values = tuple(base[field])
    extra = tuple(v for v in (extensions or {}).get(field, ()) if v not in values)
    return values + extra


def check_value(
    field: str,
    value: str | int,
    base: Mapping[str, Sequence[str | int]],
    extensions: Mapping[str, Sequence[str | int]] | None,
) -> str | int:
    """Return ``value`` if it is allowed for ``field``, else raise ``ValueError`` naming both."""
    allowed = allowed_values(field, base, extensions)
    if value not in allowed or isinstance(value, bool):
        shown = ", ".join(repr(v) for v in allowed)
        raise ValueError(f"{value!r} is not an allowed value of {field!r}; allowed: {shown}")
    return value
