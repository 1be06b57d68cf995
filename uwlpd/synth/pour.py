"""Pouring physics on a fine time grid: source tilt, flow over the lip, and the target filling up.

The model is deliberately simple and smooth: a closed source container (cylinder or frustum)
tilted about a horizontal axis pours once its liquid would rise over the lip (a weir whose head
grows with the tilt); the flow falls as a ballistic stream into the target, whose level rises with
the volume received.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

GRAVITY_M_S2 = 9.81
GRID_HZ = 600.0
"""Resolution of the timeline, samples per second."""
WEIR_COEFF = 0.02
"""Flow (m³/s) per metre of lip width per m^1.5 of head."""
MAX_FLOW_M3_S = 3e-4
MIN_FLOW_M3_S = 2e-6
"""Below this flow there is no stream."""


def smoothstep(x: F64) -> F64:
    """Cubic ease 0→1 on [0, 1], clipped outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def tilt_deg(trajectory: str, t_s: F64, duration_s: float) -> F64:
    """Tilt of the source from upright, degrees, for each time ``t_s`` (s) of a trial.

    ``partial`` tilts to horizontal and back, ``hold`` tilts to horizontal and stays, ``dump``
    rotates quickly to pointing nearly down, ``controlled`` tilts slowly, holds and returns.
    """
    u = t_s / duration_s
    if trajectory == "hold":
        return 90.0 * smoothstep((u - 0.12) / 0.28)
    if trajectory == "dump":
        return 150.0 * smoothstep((u - 0.12) / 0.10)
    if trajectory == "controlled":
        up = 75.0 * smoothstep((u - 0.12) / 0.33)
        return up - 75.0 * smoothstep((u - 0.62) / 0.2)
    up = 90.0 * smoothstep((u - 0.12) / 0.28)
    return up - 90.0 * smoothstep((u - 0.55) / 0.25)


@dataclass(frozen=True)
class SourceShape:
    """A source container: radii (bottom, top) and height, metres."""

    radius_bottom_m: float
    radius_top_m: float
    height_m: float

    @property
    def area_m2(self) -> float:
        """Mean cross-section, m²."""
        r = 0.5 * (self.radius_bottom_m + self.radius_top_m)
        return float(np.pi * r * r)

    @property
    def volume_m3(self) -> float:
        """Full volume, m³."""
        return self.area_m2 * self.height_m


@dataclass(frozen=True)
class Timeline:
    """The pour sampled at :data:`GRID_HZ`.

    Attributes:
        t_s: (N,) sample times from the start of the trial, s.
        tilt_deg: (N,) source tilt, degrees.
        flow_m3_s: (N,) flow leaving the lip, m³/s.
        poured_m3: (N,) cumulative volume that has left the source, m³.
    """

    t_s: F64
    tilt_deg: F64
    flow_m3_s: F64
    poured_m3: F64

    def at(self, name: str, t_s: float | F64) -> F64:
        """Linear interpolation of the named series at time(s) ``t_s``; clamped at both ends."""
        return np.asarray(np.interp(t_s, self.t_s, getattr(self, name)), dtype=np.float64)

    @property
    def onset_s(self) -> float | None:
        """Time the liquid first leaves the source, s; ``None`` if it never does."""
        idx = np.flatnonzero(self.flow_m3_s > MIN_FLOW_M3_S)
        return float(self.t_s[idx[0]]) if idx.size else None


def _lip_head_m(volume_m3: F64 | float, tilt: F64 | float, shape: SourceShape) -> F64:
    """Height of the liquid above the lip (negative: below it), metres."""
    level = np.asarray(volume_m3) / shape.area_m2
    tilt = np.asarray(tilt)
    capped = np.minimum(tilt, 80.0)
    lever = np.tan(np.deg2rad(capped)) + np.maximum(tilt - 80.0, 0.0) / 10.0
    return np.asarray(level - shape.height_m + shape.radius_top_m * lever)


def simulate(
    trajectory: str, fill_pct: int, shape: SourceShape, duration_s: float, lead_s: float = 0.0
) -> Timeline:
    """Integrate the pour over ``duration_s`` seconds.

    Args:
        trajectory: one of ``partial``, ``hold``, ``dump``, ``controlled``.
        fill_pct: initial fill of the source, percent of its volume (0 = empty).
        shape: the source container.
        duration_s: trial length, s.
        lead_s: seconds of trajectory already done when the recording starts (late onset off).

    Returns:
        The :class:`Timeline`.
    """
    n = int(np.ceil(duration_s * GRID_HZ)) + 2
    t = np.arange(n) / GRID_HZ
    total_s = duration_s + lead_s
    tilt = tilt_deg(trajectory, t + lead_s, total_s)
    dt = 1.0 / GRID_HZ
    volume = fill_pct / 100.0 * shape.volume_m3
    if lead_s > 0:
        pre = np.arange(0.0, lead_s, dt)
        for angle in tilt_deg(trajectory, pre, total_s):
            volume -= min(_flow(volume, float(angle), shape), volume / dt) * dt
    flow = np.zeros(n)
    for i in range(n):
        q = min(_flow(volume, float(tilt[i]), shape), volume / dt)
        flow[i] = q if q > MIN_FLOW_M3_S else 0.0
        volume -= flow[i] * dt
    return Timeline(t_s=t, tilt_deg=tilt, flow_m3_s=flow, poured_m3=np.cumsum(flow) * dt)


def _flow(volume_m3: float, tilt: float, shape: SourceShape) -> float:
    if volume_m3 <= 0:
        return 0.0
    head = float(_lip_head_m(volume_m3, tilt, shape))
    if head <= 0:
        return 0.0
    return float(min(WEIR_COEFF * 2.0 * shape.radius_top_m * head**1.5, MAX_FLOW_M3_S))


def lead_for_onset(trajectory: str, fill_pct: int, shape: SourceShape, duration_s: float) -> float:
    """Seconds to skip so the pour is already running at the first frame (late onset switched off)."""
    probe = simulate(trajectory, fill_pct, shape, duration_s)
    onset = probe.onset_s
    return 0.0 if onset is None else onset + 0.3


def stream_radius_m(flow_m3_s: F64, fall_s: F64) -> F64:
    """Radius of the falling stream, m, from its flow and the time it has fallen (continuity)."""
    v0 = 0.6
    r0 = np.sqrt(np.maximum(flow_m3_s, 0.0) / (np.pi * v0))
    return np.asarray(np.clip(r0, 0.0, 0.011) * np.sqrt(v0 / (v0 + GRAVITY_M_S2 * fall_s)))
