"""Synthetic robot pouring trials: three streams on their own clocks, written in a raw format.

:func:`write_robot_trial` writes one trial directory::

    <out>/<trial_id>/
        <trial_id>.mcap | <trial_id>.bag | color/ depth/ thermal/ timestamps.csv
        trial.yaml      RobotTrialMeta (validated by parse_trial_meta)
        truth.npz       the generator's truth (see uwlpd.synth.truth)

The directory is built under a temporary name and renamed when complete.
"""

from __future__ import annotations

import multiprocessing
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import ConfigDict, Field

from uwlpd.errors import SynthError
from uwlpd.meta import RobotTrialMeta, RobotVariables, check_id, parse_trial_meta
from uwlpd.meta.base import ParamsModel
from uwlpd.meta.vocab import ROBOT_VOCABULARY, UNSEEN_TEST_TARGETS
from uwlpd.synth import sensors
from uwlpd.synth.camera import Rig, make_rig, rig_truth
from uwlpd.synth.output import building_dir
from uwlpd.synth.render import build_static, render_view
from uwlpd.synth.scene import Phenomena, Scene
from uwlpd.synth.truth import TRUTH_FILE, Truth, save_truth
from uwlpd.synth.writers import RECORDING_NAMES, WRITERS, Topics
from uwlpd.synth.writers.threaded import ThreadedWriter

EPOCH_NS = 1_700_000_000_000_000_000
"""Default first stamp of a recording, ns since the Unix epoch."""


class ClockParams(ParamsModel):
    """One stream's clock."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "synth clock parameters"

    rate_hz: float = Field(30.0, gt=0, description="Nominal frame rate, Hz.")
    offset_ns: int = Field(0, description="Offset of the first frame from the trial start, ns.")
    jitter_ns: int = Field(1_500_000, ge=0, description="Std. dev. of stamp jitter, ns.")
    drop_prob: float = Field(0.005, ge=0, lt=1, description="Probability that a frame is dropped.")
    drift_ppm: float = Field(0.0, description="Clock rate error, parts per million.")

    def stamps(
        self, n: int, start_ns: int, rng: np.random.Generator
    ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """(stamps (n,) int64 ns, kept (n,) bool) of ``n`` nominal frames; frame 0 is never dropped."""
        t_ns = np.arange(n) * (1e9 / self.rate_hz) * (1.0 + self.drift_ppm * 1e-6)
        jitter = rng.normal(0.0, self.jitter_ns, size=n) if self.jitter_ns else np.zeros(n)
        stamps = (start_ns + self.offset_ns + np.rint(t_ns + jitter)).astype(np.int64)
        kept = rng.random(n) >= self.drop_prob
        kept[0] = True
        return stamps, kept


class RobotTrialParams(ParamsModel):
    """Everything that defines one synthetic robot trial (the same params give the same bytes)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "synth robot parameters"

    trial_id: str = Field("synth-0000", description="Trial id, also the directory name.")
    variables: RobotVariables = Field(
        default_factory=lambda: RobotVariables(
            arm="right",
            source="cup",
            target="bowl",
            fill=60,
            trajectory="hold",
            motion="minimal",
            collection="new",
        ),
        description="Experimental variables (TrialMeta).",
    )
    phenomena: Phenomena = Field(default_factory=Phenomena, description="Phenomena switches.")
    frames: int = Field(450, ge=2, description="Nominal frames per stream (30 Hz: 450 = 15 s).")
    scale: float = Field(1.0, gt=0.05, le=2.0, description="Image size factor (1 = 640x480 / 640x512).")
    seed: int = Field(0, ge=0, description="Seeds clocks, noise and the scene's random choices.")
    start_ns: int = Field(EPOCH_NS, ge=0, description="Trial start, ns since the epoch.")
    topics: Topics = Field(default_factory=Topics)
    color_clock: ClockParams = Field(default_factory=ClockParams)
    depth_clock: ClockParams = Field(default_factory=lambda: ClockParams(offset_ns=2_100_000))
    thermal_clock: ClockParams = Field(
        default_factory=lambda: ClockParams(offset_ns=11_000_000, drift_ppm=40.0)
    )

    @property
    def duration_s(self) -> float:
        """Nominal length, s."""
        return self.frames / self.color_clock.rate_hz


@dataclass
class FrameSet:
    """Nominal frame ``index`` of all three streams; an image is ``None`` where its frame is dropped."""

    index: int
    color_stamp_ns: int
    depth_stamp_ns: int
    thermal_stamp_ns: int
    rgb: NDArray[np.uint8] | None
    depth_mm: NDArray[np.uint16] | None
    thermal: NDArray[np.uint16] | None
    liquid: NDArray[np.bool_] | None
    liquid_all: NDArray[np.bool_] | None


class TrialRenderer:
    """Renders the frames of one trial; build once, then iterate :meth:`frames`."""

    def __init__(self, params: RobotTrialParams) -> None:
        self.params = params
        rng = np.random.default_rng(params.seed)
        self.scene = Scene(params.variables, params.phenomena, params.duration_s, params.seed)
        self.rig: Rig = make_rig(params.scale)
        self.static_color = build_static(self.rig.color, self.scene)
        self.static_thermal = build_static(self.rig.thermal, self.scene)
        self.color_lut = sensors.color_lut(self.scene)
        n = params.frames
        self.stamps = {
            name: clock.stamps(n, params.start_ns, rng)
            for name, clock in (
                ("color", params.color_clock),
                ("depth", params.depth_clock),
                ("thermal", params.thermal_clock),
            )
        }
        cw, ch = self.rig.color.size
        tw, th = self.rig.thermal.size
        self._noise = params.phenomena.noise
        if self._noise:
            self.color_noise = sensors.NoiseBank(
                np.rint(2.2 * rng.standard_normal((3, ch, cw, 3))).astype(np.int16)
            )
            self.depth_noise = sensors.NoiseBank.make(rng, (ch, cw))
            self.thermal_noise = sensors.NoiseBank.make(rng, (th, tw))
            self.column = (0.04 * rng.standard_normal(tw)).astype(np.float32)
            self.dropout = rng.random((3, ch, cw)) < 0.003

    def _t_s(self, stamp_ns: int) -> float:
        return (stamp_ns - self.params.start_ns) / 1e9

    def frame(self, k: int) -> FrameSet:
        """Render nominal frame ``k`` of every stream that keeps it."""
        (cs, ck), (ds, dk), (ts, tk) = self.stamps["color"], self.stamps["depth"], self.stamps["thermal"]
        out = FrameSet(k, int(cs[k]), int(ds[k]), int(ts[k]), None, None, None, None, None)
        if ck[k] or dk[k]:
            state = self.scene.state(self._t_s(out.color_stamp_ns))
            view = render_view(self.rig.color, self.static_color, self.scene, state)
            if ck[k]:
                noise = self.color_noise.get(k) if self._noise else None
                out.rgb = sensors.color_image(view, self.static_color, self.color_lut, noise)
                out.liquid = view.visible_liquid
                out.liquid_all = np.isfinite(view.liquid_t)
            if dk[k]:
                dn = self.depth_noise.get(k) if self._noise else None
                drop = self.dropout[k % 3] if self._noise else None
                out.depth_mm = sensors.depth_image(view, dn, drop)
        if tk[k]:
            state = self.scene.state(self._t_s(out.thermal_stamp_ns))
            view = render_view(self.rig.thermal, self.static_thermal, self.scene, state)
            lut = sensors.temperature_lut(self.scene, state)
            tn = np.asarray(self.thermal_noise.get(k), np.float32) if self._noise else None
            col = self.column if self._noise else None
            out.thermal = sensors.thermal_image(
                view, self.static_thermal, lut, tn, col, 1.1 * self.params.scale
            )
        return out

    def frames(self) -> Iterator[FrameSet]:
        """All nominal frames in order."""
        for k in range(self.params.frames):
            yield self.frame(k)

    def near_m(self) -> float:
        """A depth (m, color frame) between the farthest point of the source and the nearest point
        where the target's liquid can be seen (its floor, which the depth camera reads through it).

        The warm lid's heat, registered with the affine of the table depth, lands a few pixels
        off the lid (parallax), on the source's body; the filter must cover the whole source.
        """
        tg, s, sc = self.scene.target, self.scene.source, self.scene
        ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        rim = np.stack(
            [tg.radius_bottom_m * np.cos(ang), tg.radius_bottom_m * np.sin(ang), np.zeros_like(ang)], 1
        )
        target_near = float(self.rig.color.project(rim)[1].min())
        lid_far = 0.0
        for tilt in np.unique(np.round(sc.timeline.tilt_deg[::30])):
            rot, base = sc.source_pose(float(tilt))
            for z in np.linspace(0.0, s.height_m, 6):
                ring = np.stack(
                    [s.radius_top_m * np.cos(ang), s.radius_top_m * np.sin(ang), np.full_like(ang, z)], 1
                )
                lid_far = max(lid_far, float(self.rig.color.project(base + ring @ rot.T)[1].max()))
        return (
            round(0.5 * (lid_far + target_near), 4)
            if lid_far < target_near
            else round(target_near - 0.005, 4)
        )

    def meta(self) -> RobotTrialMeta:
        """The trial's ``trial.yaml`` contents."""
        p = self.params
        on = ", ".join(name for name, value in p.phenomena.model_dump().items() if value) or "none"
        data: dict[str, object] = {
            "trial_id": p.trial_id,
            "domain": "robot",
            "variables": p.variables.model_dump(mode="json"),
            "description": f"uwlpd synthetic robot trial (seed {p.seed}; phenomena: {on})",
            "synthetic": True,
            "color_camera": self.rig.color.model.model_dump(mode="json"),
            "thermal_camera": self.rig.thermal.model.model_dump(mode="json"),
        }
        if p.phenomena.lid:
            data["near_m"] = self.near_m()
        meta = parse_trial_meta(data)
        assert isinstance(meta, RobotTrialMeta)
        return meta

    def truth(
        self, color_stamp_ns: NDArray[np.int64], liquid: NDArray[np.uint8], liquid_all: NDArray[np.uint8]
    ) -> Truth:
        """Truth of the recorded color frames."""
        rig = self.rig
        depth_m = float(rig.color.project(np.zeros(3))[1])
        n_c = rig.color.rotation.T @ np.array([0.0, 0.0, 1.0])
        d = -float(n_c @ rig.color.to_camera(np.zeros(3)))
        onset = self.scene.onset_s
        onset_frame = -1
        if onset is not None:
            hits = np.flatnonzero((color_stamp_ns - self.params.start_ns) / 1e9 >= onset)
            onset_frame = int(hits[0]) if hits.size else -1
        return Truth(
            kind="robot",
            **rig_truth(rig, depth_m),
            color_stamp_ns=color_stamp_ns,
            table_plane=np.array([*n_c, d]),
            onset_frame=onset_frame,
            liquid=liquid,
            liquid_all=liquid_all,
        )


_WORKER_RENDERER: TrialRenderer | None = None
"""The renderer a forked worker process inherits (set just before the pool forks)."""


def _render_frame(index: int) -> FrameSet:
    assert _WORKER_RENDERER is not None
    return _WORKER_RENDERER.frame(index)


def _pooled_frames(pool: Any, count: int, window: int) -> Iterator[FrameSet]:
    pending: deque[Any] = deque()
    for k in range(count):
        pending.append(pool.apply_async(_render_frame, (k,)))
        if len(pending) >= window:
            yield pending.popleft().get()
    while pending:
        yield pending.popleft().get()


@contextmanager
def frame_source(renderer: TrialRenderer, workers: int = 1) -> Iterator[Iterator[FrameSet]]:
    """The trial's frames in order, rendered here or by ``workers`` forked processes.

    Workers inherit ``renderer`` when they fork (nothing is rebuilt); at most ``4 * workers``
    frames are in flight. Inside a daemonic process (a pool worker) rendering stays in-process.
    """
    global _WORKER_RENDERER
    if (
        workers <= 1
        or multiprocessing.current_process().daemon
        or "fork" not in multiprocessing.get_all_start_methods()
    ):
        yield renderer.frames()
        return
    _WORKER_RENDERER = renderer
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            yield _pooled_frames(pool, renderer.params.frames, 4 * workers)
    finally:
        _WORKER_RENDERER = None


def write_robot_trial(
    out_dir: Path, params: RobotTrialParams, fmt: str = "mcap", overwrite: bool = False, workers: int = 1
) -> Path:
    """Generate one trial and write it to ``out_dir / params.trial_id``.

    Args:
        out_dir: parent directory (created).
        params: the trial.
        fmt: a format of :data:`~uwlpd.synth.writers.WRITERS` (``mcap``, ``mcap-ros1``, ``ros1``, ``folder``).
        overwrite: replace an existing trial directory.
        workers: processes that render frames (the writer runs on a thread of this one); the
            output is the same for any number.

    Returns:
        The trial directory.

    Raises:
        SynthError: unknown format or invalid trial id.
        SynthOutputExistsError: the trial directory exists and ``overwrite`` is false.
    """
    if fmt not in WRITERS:
        raise SynthError(f"unknown recording format {fmt!r}; choose one of {', '.join(WRITERS)}")
    check_id(params.trial_id)
    with building_dir(out_dir, params.trial_id, overwrite) as tmp:
        renderer = TrialRenderer(params)
        rec = tmp / RECORDING_NAMES[fmt].format(trial_id=params.trial_id)
        with frame_source(renderer, workers) as frames:
            inner = WRITERS[fmt](rec, renderer.rig.color.model, renderer.rig.thermal.model, params.topics)
            stamps, masks, masks_all = _record(frames, ThreadedWriter(inner))
        meta = renderer.meta().model_dump(mode="json", exclude_none=True)
        (tmp / "trial.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
        save_truth(tmp / TRUTH_FILE, renderer.truth(stamps, masks, masks_all))
    return out_dir / params.trial_id


def _record(
    frames: Iterator[FrameSet], writer: ThreadedWriter
) -> tuple[NDArray[np.int64], NDArray[np.uint8], NDArray[np.uint8]]:
    """Write every kept frame; return the recorded color stamps (T,) and true masks (T, H, W)."""
    stamps, masks, masks_all = [], [], []
    try:
        for fs in frames:
            if fs.rgb is not None and fs.liquid is not None and fs.liquid_all is not None:
                writer.write_color(fs.color_stamp_ns, fs.rgb)
                stamps.append(fs.color_stamp_ns)
                masks.append(fs.liquid)
                masks_all.append(fs.liquid_all)
            if fs.depth_mm is not None:
                writer.write_depth(fs.depth_stamp_ns, fs.depth_mm)
            if fs.thermal is not None:
                writer.write_thermal(fs.thermal_stamp_ns, fs.thermal)
    finally:
        writer.close()
    as_u8 = np.uint8
    return np.array(stamps, np.int64), np.stack(masks).astype(as_u8), np.stack(masks_all).astype(as_u8)


TRAINING_TARGETS = tuple(str(t) for t in ROBOT_VOCABULARY["target"] if t not in UNSEEN_TEST_TARGETS)

TARGET_SETS: dict[str, tuple[str, ...]] = {
    "training": TRAINING_TARGETS,
    "unseen": UNSEEN_TEST_TARGETS,
    "all": TRAINING_TARGETS + UNSEEN_TEST_TARGETS,
}
"""Targets a random trial set draws from: the paper's training targets, the four it holds out for
testing (:data:`~uwlpd.meta.vocab.UNSEEN_TEST_TARGETS`), or both."""


def random_trial_params(index: int, seed: int, targets: str = "training", **overrides: object) -> RobotTrialParams:
    """Trial ``index`` of a seeded random set: variables drawn from the robot vocabulary.

    Args:
        index: position in the set; the trial id is ``synth-<seed>-<index>``.
        seed: seed of the whole set.
        targets: which targets to draw from, a key of :data:`TARGET_SETS` (default the training
            targets; ``unseen`` makes a held-out test set).
        **overrides: any :class:`RobotTrialParams` field (``frames``, ``scale``, ``phenomena``, ...).

    Raises:
        SynthError: ``targets`` is not a key of :data:`TARGET_SETS`.
    """
    if targets not in TARGET_SETS:
        raise SynthError(f"unknown target set {targets!r}; choose one of {', '.join(TARGET_SETS)}")
    rng = np.random.default_rng([seed, index])

    def pick(values: tuple[object, ...]) -> object:
        return values[int(rng.integers(len(values)))]

    variables = RobotVariables(
        arm=str(pick(ROBOT_VOCABULARY["arm"])),
        source=str(pick(ROBOT_VOCABULARY["source"])),
        target=str(pick(TARGET_SETS[targets])),
        fill=int(str(pick(ROBOT_VOCABULARY["fill"]))),
        trajectory=str(pick(("partial", "hold", "dump"))),
        motion=str(pick(ROBOT_VOCABULARY["motion"])),
        collection="new",
    )
    fields: dict[str, object] = {
        "trial_id": f"synth-{seed:04d}-{index:04d}",
        "variables": variables,
        "seed": seed * 1000 + index,
        "start_ns": EPOCH_NS + index * 60_000_000_000,
    }
    fields.update(overrides)
    return RobotTrialParams.model_validate(fields)
