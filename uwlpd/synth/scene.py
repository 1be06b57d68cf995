"""The robot pouring scene: what stands where, and where everything is at a given time.

:class:`Scene` is built once per trial from the experimental variables and the phenomena
switches; :meth:`Scene.state` gives the pose of every moving thing at a time ``t_s``. Rendering
lives in :mod:`uwlpd.synth.render`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from uwlpd.errors import SynthError
from uwlpd.meta import RobotVariables
from uwlpd.synth.pour import GRAVITY_M_S2, SourceShape, Timeline, lead_for_onset, simulate, stream_radius_m

F64 = NDArray[np.float64]


class Obj(IntEnum):
    """Object ids of the render buffers (uint8). Ids from TARGET_OUT on move; LIQUID ids are liquid."""

    NONE = 0
    WALL = 1
    FLOOR = 2
    TABLE = 3
    SPILL = 4
    ROBOT = 5
    TARGET_OUT = 6
    TARGET_IN = 7
    SOURCE = 8
    LID = 9
    PERSON = 10
    SKIN = 11
    SLEEVE = 12
    POOL = 13
    STREAM = 14


N_OBJ = len(Obj)
FIRST_DYNAMIC = int(Obj.TARGET_OUT)


class Phenomena(BaseModel):
    """Switchable phenomena that the ground-truth steps exist for. All on by default except lid."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    spill: bool = Field(False, description="Warm patch of spilled liquid soaked into the towel (not liquid).")
    lid: bool = Field(False, description="Warm lid on the source, nearer the camera than the target.")
    late_onset: bool = Field(True, description="Liquid appears only after the first frames.")
    noise: bool = Field(True, description="Sensor noise and depth dropouts.")

    @classmethod
    def from_names(cls, names: list[str] | tuple[str, ...]) -> Phenomena:
        """Switch on exactly the named phenomena (``spill``, ``lid``, ``late_onset``, ``noise``)."""
        unknown = sorted(set(names) - set(cls.model_fields))
        if unknown:
            allowed = ", ".join(cls.model_fields)
            raise SynthError(f"unknown phenomena {unknown}; allowed: {allowed}")
        return cls(**{name: name in names for name in cls.model_fields})


@dataclass(frozen=True)
class SceneVariables:
    """The variables a scene is built from (a subset of RobotVariables, open to sim targets)."""

    source: str
    target: str
    fill: int
    trajectory: str
    motion: str = "minimal"
    arm: str = "right"


@dataclass(frozen=True)
class TargetShape:
    """An open target container: radii (bottom, top), height and floor thickness, metres; RGB color."""

    radius_bottom_m: float
    radius_top_m: float
    height_m: float
    floor_m: float
    rgb: tuple[int, int, int]

    @property
    def flare(self) -> float:
        """Radius growth per metre of height."""
        return (self.radius_top_m - self.radius_bottom_m) / self.height_m

    def radius_at(self, z_m: float) -> float:
        """Wall radius at height ``z_m``."""
        return self.radius_bottom_m + self.flare * z_m

    def level_m(self, volume_m3: float) -> float:
        """Liquid level above the table for ``volume_m3`` inside, capped 5 mm under the rim."""
        z, dz = self.floor_m, 0.001
        left = volume_m3
        while left > 0 and z < self.height_m - 0.005:
            left -= np.pi * self.radius_at(z) ** 2 * dz
            z += dz
        return z


SOURCES: dict[str, tuple[SourceShape, tuple[int, int, int]]] = {
    "cup": (SourceShape(0.035, 0.042, 0.10), (70, 80, 150)),
    "bottle": (SourceShape(0.034, 0.034, 0.20), (165, 168, 175)),
    "mug": (SourceShape(0.042, 0.042, 0.16), (35, 35, 40)),
}
"""Source containers by name: shape and body color (sRGB)."""

TARGETS: dict[str, TargetShape] = {
    "bowl": TargetShape(0.055, 0.095, 0.075, 0.010, (225, 225, 218)),
    "fruit_bowl": TargetShape(0.07, 0.125, 0.085, 0.012, (80, 150, 95)),
    "pan": TargetShape(0.105, 0.115, 0.050, 0.006, (70, 70, 75)),
    "small_bowl": TargetShape(0.04, 0.065, 0.050, 0.008, (200, 85, 60)),
    "tan_mug": TargetShape(0.04, 0.042, 0.095, 0.010, (200, 170, 120)),
    "redgray_mug": TargetShape(0.04, 0.042, 0.095, 0.010, (160, 70, 70)),
    "blue_bowl": TargetShape(0.05, 0.085, 0.065, 0.010, (60, 90, 180)),
    "tan_bowl": TargetShape(0.05, 0.09, 0.07, 0.010, (190, 160, 110)),
    "gold_mug": TargetShape(0.04, 0.042, 0.10, 0.010, (200, 160, 40)),
    "teal_mug": TargetShape(0.04, 0.042, 0.095, 0.010, (40, 150, 150)),
    "dog_dish": TargetShape(0.10, 0.11, 0.045, 0.008, (150, 40, 40)),
}
"""Target containers by name."""

LID_BAND_M = 0.022
"""Height of the lid band at the top of the source, metres."""
STREAM_VERTICES = 16
SPILL_CENTER_M = (0.13, -0.12)
SPILL_RADII_M = (0.06, 0.035)


@dataclass(frozen=True)
class State:
    """Where everything is at one instant.

    Attributes:
        t_s: time from the trial start, s.
        tilt_deg: source tilt from upright.
        source_rotation: (3, 3) local-to-world rotation of the source.
        source_base_m: (3,) centre of the source's bottom.
        target_center_m: (3,) centre of the target's base on the table.
        level_m: liquid level in the target above the table (≤ floor: empty).
        stream_m: (K, 3) stream axis vertices, or ``None`` without a stream.
        stream_radius_m: (K,) stream radius at each vertex (0 where no liquid).
        person_m: (3,) torso centre of the background person, or ``None``.
        hand_m: (3,) centre of the hand holding the target, or ``None``.
    """

    t_s: float
    tilt_deg: float
    source_rotation: F64
    source_base_m: F64
    target_center_m: F64
    level_m: float
    stream_m: F64 | None
    stream_radius_m: F64 | None
    person_m: F64 | None
    hand_m: F64 | None


def rot_y(angle_deg: float) -> F64:
    """(3, 3) rotation about the world y axis; positive turns +z towards +x."""
    a = np.deg2rad(angle_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class Scene:
    """One trial's scene.

    Args:
        variables: the trial's experimental variables (source, target, fill, trajectory, motion, arm).
        phenomena: which phenomena are switched on.
        duration_s: trial length, s.
        seed: seeds the background person and the hand's motion.
    """

    def __init__(
        self, variables: RobotVariables | SceneVariables, phenomena: Phenomena, duration_s: float, seed: int
    ) -> None:
        self.variables = variables
        self.phenomena = phenomena
        self.duration_s = duration_s
        self.source, self.source_rgb = SOURCES.get(variables.source, SOURCES["cup"])
        self.target = TARGETS.get(variables.target, TARGETS["bowl"])
        self.pour_sign = 1.0 if variables.arm == "right" else -1.0
        rng = np.random.default_rng(seed)
        self._phase = rng.uniform(0, 2 * np.pi, size=4)
        self.person_rgb = tuple(int(v) for v in rng.integers(40, 200, size=3))
        s = self.source
        lead = 0.0
        if not phenomena.late_onset:
            lead = lead_for_onset(variables.trajectory, variables.fill, s, duration_s)
        self.timeline: Timeline = simulate(variables.trajectory, variables.fill, s, duration_s, lead)
        self.pivot_m = np.array(
            [-self.pour_sign * (s.height_m / 2 + 0.01), 0.0, self.target.height_m + 0.10 + s.radius_top_m]
        )

    @property
    def onset_s(self) -> float | None:
        """Time the liquid first leaves the source, s."""
        return self.timeline.onset_s

    def source_pose(self, tilt: float) -> tuple[F64, F64]:
        """(rotation (3, 3), base centre (3,)) of the source tilted by ``tilt`` degrees."""
        rot = rot_y(self.pour_sign * tilt)
        base = self.pivot_m + rot @ np.array([0.0, 0.0, -self.source.height_m / 2])
        return rot, base

    def lip_m(self, tilt: float) -> F64:
        """(3,) world position of the pouring lip at ``tilt`` degrees."""
        rot, base = self.source_pose(tilt)
        local = np.array([self.pour_sign * self.source.radius_top_m, 0.0, self.source.height_m])
        return np.asarray(base + rot @ local)

    def target_center(self, t_s: float) -> F64:
        """(3,) target base centre; moved by the hand under high motion."""
        if self.variables.motion != "high":
            return np.zeros(3)
        amp = 0.6 * self.target.radius_bottom_m
        p = self._phase
        return np.array(
            [
                amp * np.sin(2 * np.pi * t_s / 2.3 + p[0]),
                0.6 * amp * np.sin(2 * np.pi * t_s / 3.7 + p[1]),
                0.0,
            ]
        )

    def _stream(self, t_s: float, level_m: float) -> tuple[F64, F64] | None:
        drop_m = float(self.lip_m(90.0)[2]) - self.target.floor_m
        fall_max = float(np.sqrt(2 * max(drop_m + 0.1, 0.01) / GRAVITY_M_S2))
        tau = np.linspace(0.0, fall_max, STREAM_VERTICES)
        t_emit = t_s - tau
        flow = self.timeline.at("flow_m3_s", t_emit)
        flow[t_emit < 0] = 0.0
        if not np.any(flow > 0):
            return None
        tilts = self.timeline.at("tilt_deg", t_emit)
        lips = np.stack([self.lip_m(float(a)) for a in tilts])
        fall_to = lips[:, 2] - level_m
        tau_land = np.sqrt(2 * np.maximum(fall_to, 1e-4) / GRAVITY_M_S2)
        vx = np.clip(-lips[:, 0] / tau_land, -0.8, 0.8)
        pts = lips + np.stack([vx * tau, np.zeros_like(tau), -0.5 * GRAVITY_M_S2 * tau**2], axis=1)
        radii = stream_radius_m(flow, tau)
        radii[pts[:, 2] < level_m - 0.01] = 0.0
        return pts, radii

    def state(self, t_s: float) -> State:
        """Poses of everything at time ``t_s`` (s from the trial start)."""
        tilt = float(self.timeline.at("tilt_deg", t_s))
        rot, base = self.source_pose(tilt)
        poured = float(self.timeline.at("poured_m3", t_s - 0.15))
        level = self.target.level_m(poured) if poured > 0 else 0.0
        stream = self._stream(t_s, max(level, self.target.floor_m))
        center = self.target_center(t_s)
        person = hand = None
        if self.variables.motion == "moderate":
            x = 0.55 * np.sin(2 * np.pi * t_s / 7.0 + self._phase[2])
            person = np.array([x, 0.85, 0.25])
        if self.variables.motion == "high":
            side = self.pour_sign * (self.target.radius_at(0.6 * self.target.height_m) + 0.03)
            hand = center + np.array([side, -0.015, 0.6 * self.target.height_m])
        return State(
            t_s=t_s,
            tilt_deg=tilt,
            source_rotation=rot,
            source_base_m=base,
            target_center_m=center,
            level_m=level,
            stream_m=None if stream is None else stream[0],
            stream_radius_m=None if stream is None else stream[1],
            person_m=person,
            hand_m=hand,
        )
