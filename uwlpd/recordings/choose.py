"""Which image topic becomes which stream: overrides, the only candidate, or a name hint."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from uwlpd.errors import NoImageStreamsError, RecordingError, UnsupportedEncodingError
from uwlpd.recordings.base import ROLES, UnusedTopic

_NAME_HINTS = {
    "color": ("color", "rgb", "image_color"),
    "depth": ("depth",),
    "thermal": ("thermal", "lwir", "infrared", "flir", "ir/"),
}


@dataclass(frozen=True)
class StreamCandidate:
    """An image topic found in a recording, described by its first message, before decoding.

    Attributes:
        topic: the topic name.
        description: what it holds (``Image rgb8``, ``CompressedImage 'png'``, ...).
        role: the role its encoding suggests; ``None`` when it cannot be read.
        problem: why it cannot be read (unsupported message or image encoding, compressed
            format); ``None`` when it can.
    """

    topic: str
    description: str
    role: str | None
    problem: str | None = None


def choose_streams(
    candidates: Sequence[StreamCandidate], overrides: Mapping[str, str | None], where: str
) -> tuple[dict[str, str], tuple[UnusedTopic, ...]]:
    """Pick the topic of each role present, and say why every other image topic is not used.

    Overrides are taken first; every other role takes its only readable candidate, or among
    several the one whose name carries the role's hint. A role without a candidate is left out.

    Returns:
        The topic of each role found (roles in ``ROLES`` order), and the unused topics.

    Raises:
        NoImageStreamsError: no image topics at all.
        RecordingError: an override names no image topic, or a choice is ambiguous (the
            message lists the candidates and the override option).
        UnsupportedEncodingError: an override names a topic that cannot be read, or no image
            topic can be read (the message lists each with why).
    """
    if not candidates:
        raise NoImageStreamsError(f"{where}: no image streams (no sensor_msgs/Image or CompressedImage messages)")
    topics = {c.topic: c for c in candidates}
    chosen: dict[str, str] = {}
    for role in ROLES:
        override = overrides.get(role)
        if override:
            chosen[role] = _overridden(role, override, topics, where)
    for role in ROLES:
        if role not in chosen and (topic := _pick(role, candidates, set(chosen.values()), where)):
            chosen[role] = topic
    if not chosen:
        listing = "".join(f"\n  - {_unused(c, chosen)}" for c in candidates)
        raise UnsupportedEncodingError(f"{where}: no image topic uwlpd can read:{listing}")
    used = set(chosen.values())
    unused = tuple(_unused(c, chosen) for c in candidates if c.topic not in used)
    return {role: chosen[role] for role in ROLES if role in chosen}, unused


def _overridden(role: str, topic: str, topics: Mapping[str, StreamCandidate], where: str) -> str:
    found = topics.get(topic)
    if found is None:
        raise RecordingError(
            f"{where}: --{role}-topic {topic!r} is not an image topic; image topics: " + ", ".join(sorted(topics))
        )
    if found.problem is not None:
        raise UnsupportedEncodingError(f"{where} topic {topic}: {found.problem}")
    return topic


def _pick(role: str, candidates: Sequence[StreamCandidate], taken: set[str], where: str) -> str | None:
    matching = [c for c in candidates if c.topic not in taken and c.role == role and c.problem is None]
    if len(matching) > 1:
        hinted = [c for c in matching if any(h in c.topic.lower() for h in _NAME_HINTS[role])]
        matching = hinted if len(hinted) == 1 else matching
    if len(matching) > 1:
        raise RecordingError(
            f"{where}: several {role} image streams ({', '.join(c.topic for c in matching)}); "
            f"choose one with --{role}-topic"
        )
    return matching[0].topic if matching else None


def _unused(candidate: StreamCandidate, chosen: Mapping[str, str]) -> UnusedTopic:
    if candidate.problem is not None:
        reason = candidate.problem
    elif candidate.role is not None and candidate.role in chosen:
        reason = f"a {candidate.role} stream by its encoding, but {candidate.role} is {chosen[candidate.role]}"
    else:
        reason = "not chosen"
    return UnusedTopic(candidate.topic, candidate.description, reason)
