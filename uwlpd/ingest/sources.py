"""What an ingest reads: sources of trials, and what one run reports.

A :class:`Source` is one input that becomes one trial: a robot recording
(:class:`~uwlpd.ingest.trial.RecordingSource`) or a folder of simulated renders
(:class:`~uwlpd.ingest.sim.RenderSource`). :func:`uwlpd.ingest.batch.ingest_sources` writes any
mix of them and reports each as a :class:`TrialOutcome` in one :class:`IngestReport`. Sources
travel to worker processes, so they hold only what pickles (paths, metadata, parameters).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta

AnyMeta = RobotTrialMeta | SimTrialMeta


@dataclass
class ConvertedTrial:
    """A trial ready to be written: metadata, arrays, extra array attributes, timings per stage (s)."""

    meta: AnyMeta
    arrays: dict[str, Any]
    timings_s: dict[str, float] = field(default_factory=dict)
    array_attrs: dict[str, dict[str, Any]] = field(default_factory=dict)


class Source(Protocol):
    """One input of an ingest, which becomes one trial."""

    @property
    def name(self) -> str:
        """The input's path, as reports name it."""

    def trial_id(self) -> str | None:
        """The id its trial will have, if known before converting it (``None``: not known)."""

    def convert(self, vocabulary: dict[str, list[str | int]] | None) -> ConvertedTrial:
        """Read and label it (raises a :class:`~uwlpd.errors.UwlpdError` when it cannot be ingested)."""


@dataclass(frozen=True)
class TrialOutcome:
    """What became of one source."""

    recording: str
    trial_id: str | None
    status: str  # "written", "skipped", "failed"
    error: str = ""
    frames: int = 0
    seconds: float = 0.0
    timings_s: dict[str, float] = field(default_factory=dict)


@dataclass
class IngestReport:
    """The outcome of every source of a run."""

    dataset: str
    outcomes: list[TrialOutcome] = field(default_factory=list)

    @property
    def failed(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]

    @property
    def written(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "written"]

    @property
    def skipped(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "skipped"]

    def summary(self) -> str:
        """One line per failed source after a count of each outcome."""
        counts = {s: sum(o.status == s for o in self.outcomes) for s in ("written", "skipped", "failed")}
        lines = [f"{self.dataset}: " + ", ".join(f"{n} {s}" for s, n in counts.items())]
        lines += [f"  FAILED {o.recording}: {o.error}" for o in self.failed]
        return "\n".join(lines)
