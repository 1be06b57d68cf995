"""Dataset-level metadata stored in the root ``dataset`` attribute."""

from __future__ import annotations

from pydantic import Field, field_validator

from uwlpd.meta.base import StrictModel
from uwlpd.meta.vocab import ROBOT_VOCABULARY, SIM_VOCABULARY

SEMVER_PATTERN = r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(-[0-9A-Za-z.-]+)?$"


class DatasetInfo(StrictModel):
    """What a dataset is: name, content version, license, how to cite it.

    ``version`` is the *content* version (semver: patch = same data re-encoded, minor = trials
    added, major = existing trials changed); the *format* version is the separate
    ``uwlpd_format`` root attribute.
    """

    name: str = Field(min_length=1, max_length=200)
    version: str = Field("0.1.0", pattern=SEMVER_PATTERN, description="Content version (semver).")
    description: str = ""
    license: str = Field("CC-BY-4.0", description="SPDX license identifier of the data.")
    citation: str = ""
    homepage: str = ""
    authors: list[str] = Field(default_factory=list)
    created: str = Field("", description="ISO 8601 UTC time the dataset was created.")
    vocabulary: dict[str, list[str | int]] = Field(
        default_factory=dict,
        description="Extensions of the variable vocabularies, by variable name.",
    )

    @field_validator("vocabulary")
    @classmethod
    def _known_variables(cls, value: dict[str, list[str | int]]) -> dict[str, list[str | int]]:
        known = set(ROBOT_VOCABULARY) | set(SIM_VOCABULARY)
        for name in value:
            if name not in known:
                raise ValueError(
                    f"vocabulary extends unknown variable {name!r}; variables with a vocabulary: "
                    + ", ".join(sorted(known))
                )
        return value
