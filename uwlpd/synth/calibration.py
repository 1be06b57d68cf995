"""Synthetic calibration recordings: a checkerboard held at several poses around the working depth.

The poses step from ``depth_span_m`` nearer than the working depth to the working depth, so the
recording measures the parallax of the cameras' baseline as well as their affine.

The board (default 9x6 inner corners) is seen by both cameras. In thermal the contrast is
inverted, as with the paper's lamp-heated board (dark squares absorb more light and read warmer),
and the image is blurred and noisy like an LWIR frame. Between poses the board is out of view for
a few frames. The recording directory holds the recording, ``calibration.yaml`` (board and
cameras) and ``truth.npz`` with the exact affine at the board depth and the true corners.

Options for the cases real rigs bring: no depth stream (``depth=False``), and a thermal lens with
barrel distortion (``thermal_k1``): the thermal image is rendered through a pinhole and then
distorted, its CameraInfo carries the coefficients, and the true corners are the distorted ones
(the truth's affine holds between *undistorted* thermal pixels and color).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import ConfigDict, Field

from uwlpd.errors import SynthError
from uwlpd.meta import BoardSpec, CameraModel, check_id
from uwlpd.meta.base import ParamsModel
from uwlpd.meta.geometry import Lens
from uwlpd.synth import sensors
from uwlpd.synth.camera import Camera, Rig, make_rig, rig_truth
from uwlpd.synth.output import building_dir
from uwlpd.synth.render import StaticLayer, build_static
from uwlpd.synth.robot import EPOCH_NS, ClockParams
from uwlpd.synth.scene import Phenomena, Scene, SceneVariables
from uwlpd.synth.truth import TRUTH_FILE, Truth, save_truth
from uwlpd.synth.writers import RECORDING_NAMES, WRITERS, Topics
from uwlpd.synth.writers.threaded import ThreadedWriter

F64 = NDArray[np.float64]
WARM_C, COOL_C = 33.0, 22.8
"""Thermal board: dark squares (warm) and light squares, °C."""


class BoardRecordingParams(ParamsModel):
    """A checkerboard calibration recording."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "synth calibration parameters"

    recording_id: str = Field("synth-calib", description="Directory name of the recording.")
    board: BoardSpec = Field(default_factory=BoardSpec, description="Inner corners (cols x rows).")
    square_m: float = Field(0.03, gt=0, description="Side of one square, metres.")
    margin_m: float = Field(0.02, ge=0, description="White border around the squares, metres.")
    poses: int = Field(10, ge=1, description="Board poses.")
    frames_per_pose: int = Field(5, ge=1, description="Frames the board is held still at each pose.")
    gap_frames: int = Field(2, ge=0, description="Frames with the board out of view before each pose.")
    depth_span_m: float = Field(
        0.15, ge=0, description="The poses step from this much nearer than the working depth to it, m."
    )
    tilt_deg: float = Field(6.0, ge=0, description="Largest board tilt out of the image plane, degrees.")
    spread: float = Field(
        1.0, gt=0, le=3.0, description="How far from the centre the boards are placed, as a factor of the default "
        "(larger reaches the image corners, as a lens calibration needs)."
    )
    scale: float = Field(1.0, gt=0.05, le=2.0, description="Image size factor.")
    seed: int = Field(0, ge=0)
    noise: bool = Field(True, description="Sensor noise.")
    depth: bool = Field(True, description="Write the depth stream (a rig without depth: False).")
    thermal_k1: float = Field(
        0.0, ge=-0.6, le=0.3, description="Radial distortion k1 of the thermal lens (barrel: negative, e.g. -0.3)."
    )
    start_ns: int = Field(EPOCH_NS, ge=0)
    topics: Topics = Field(default_factory=Topics)

    @property
    def frames(self) -> int:
        """Frames per stream."""
        return self.poses * (self.frames_per_pose + self.gap_frames)


def board_corners_local(board: BoardSpec, square_m: float) -> F64:
    """(rows * cols, 3) inner corners in the board frame (centred, z = 0), row-major, metres."""
    i, j = np.meshgrid(np.arange(1, board.cols + 1), np.arange(1, board.rows + 1))
    u = i * square_m - (board.cols + 1) * square_m / 2
    v = j * square_m - (board.rows + 1) * square_m / 2
    return np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)


def _rot(ax: float, ay: float, az: float) -> F64:
    a, b, c = np.deg2rad([ax, ay, az])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return np.asarray(rx @ ry @ rz)


def board_poses(params: BoardRecordingParams, rig: Rig, depth_m: float) -> list[tuple[F64, F64]]:
    """(world rotation (3, 3), world centre (3,)) of each pose: spread over the thermal view, fully
    visible in both cameras and above the table."""
    rng = np.random.default_rng(params.seed)
    half = (
        np.array([(params.board.cols + 1) / 2, (params.board.rows + 1) / 2]) * params.square_m
        + params.margin_m
    )
    outline = np.array([[sx * half[0], sy * half[1], 0.0] for sx in (-1, 1) for sy in (-1, 1)])
    poses: list[tuple[F64, F64]] = []
    for _ in range(200 * params.poses):
        if len(poses) == params.poses:
            break
        level = len(poses) / max(params.poses - 1, 1) - 1.0 if params.poses > 1 else 0.0
        z = depth_m + (level + 0.05 * rng.uniform(-1, 1)) * params.depth_span_m
        xy = rng.uniform(-1, 1, size=2) * np.array([0.13, 0.09]) * params.spread * z / 0.68
        tilt_x, tilt_y = (float(a) for a in rng.uniform(-1, 1, size=2) * params.tilt_deg)
        rot_c = _rot(tilt_x, tilt_y, float(rng.uniform(-10, 10)))
        rot_w = rig.color.rotation @ rot_c
        center_w = rig.color.position_m + rig.color.rotation @ np.array([xy[0], xy[1], z])
        corners_w = center_w + outline @ rot_w.T
        if corners_w[:, 2].min() > 0.02 and all(
            _inside(cam, corners_w, 6.0) for cam in (rig.color, rig.thermal)
        ):
            poses.append((rot_w, center_w))
    if len(poses) < params.poses:
        raise SynthError(
            f"could not place {params.poses} board poses in view; use a smaller board or fewer poses"
        )
    return poses


def _inside(camera: Camera, points_m: F64, pad_px: float) -> bool:
    px, z = camera.project(points_m)
    w, h = camera.size
    inside = np.all(px >= pad_px, axis=1) & (px[:, 0] < w - pad_px) & (px[:, 1] < h - pad_px)
    return bool(np.all(z > 0) and np.all(inside))


SUBPIXEL_OFFSETS = ((-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25))
"""Sample offsets (px) for anti-aliasing the board edges (4 samples per pixel)."""


def _board_hits(camera: Camera, pose: tuple[F64, F64], params: BoardRecordingParams) -> tuple[F64, F64, F64]:
    """Board depth (H, W) (inf off the board), board coverage and dark-square coverage (H, W) in 0-1."""
    rot, center = pose
    n = rot[:, 2]
    w, h = camera.size
    base = camera.dirs.reshape(-1, 3).astype(np.float64)
    step_x = camera.rotation[:, 0] / camera.model.fx
    step_y = camera.rotation[:, 1] / camera.model.fy
    cols, rows, sq, m = params.board.cols + 1, params.board.rows + 1, params.square_m, params.margin_m
    t_center = np.full(len(base), np.inf)
    on_sum = np.zeros(len(base))
    dark_sum = np.zeros(len(base))
    for dx, dy in SUBPIXEL_OFFSETS:
        d = base + dx * step_x + dy * step_y
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((center - camera.position_m) @ n) / (d @ n)
        local = (camera.position_m + d * t[:, None] - center) @ rot
        u, v = local[:, 0] + cols * sq / 2, local[:, 1] + rows * sq / 2
        on = (t > 0) & (u > -m) & (u < cols * sq + m) & (v > -m) & (v < rows * sq + m)
        squares = (u >= 0) & (u < cols * sq) & (v >= 0) & (v < rows * sq)
        dark = squares & ((np.floor(u / sq) + np.floor(v / sq)) % 2 == 0)
        on_sum += on
        dark_sum += dark
        t_center = np.where(on, np.minimum(t_center, t), t_center)
    k = len(SUBPIXEL_OFFSETS)
    return t_center.reshape(h, w), (on_sum / k).reshape(h, w), (dark_sum / k).reshape(h, w)


def _frame_images(
    rig: Rig,
    statics: tuple[StaticLayer, StaticLayer],
    pose: tuple[F64, F64] | None,
    params: BoardRecordingParams,
    rng: np.random.Generator,
    lens_grid: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.uint16], NDArray[np.uint16]]:
    sc, st = statics
    rgb = sc.rgb.copy()
    depth_m = sc.t.astype(np.float64).copy()
    temp = st.temp_c.copy()
    if pose is not None:
        t_c, on_c, dark_c = _board_hits(rig.color, pose, params)
        front = t_c < depth_m
        board_rgb = 232.0 - 204.0 * dark_c[front] / np.maximum(on_c[front], 1e-9)
        mix = on_c[front][:, None]
        rgb[front] = (mix * board_rgb[:, None] + (1 - mix) * rgb[front]).astype(np.uint8)
        depth_m[front] = t_c[front]
        t_t, on_t, dark_t = _board_hits(rig.thermal, pose, params)
        front_t = t_t < st.t
        board_c = COOL_C + (WARM_C - COOL_C) * dark_t[front_t] / np.maximum(on_t[front_t], 1e-9)
        temp[front_t] = on_t[front_t] * board_c + (1 - on_t[front_t]) * temp[front_t]
    rgb = np.asarray(cv2.GaussianBlur(rgb, (0, 0), 0.6), np.uint8)
    if lens_grid is not None:  # through the thermal lens: each raw pixel sees its undistorted point
        temp = np.asarray(cv2.remap(temp, *lens_grid, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))
    temp = np.asarray(cv2.GaussianBlur(temp, (0, 0), 1.3 * params.scale), np.float32)
    if params.noise:
        rgb = np.clip(rgb + 2.0 * rng.standard_normal(rgb.shape, dtype=np.float32), 0, 255).astype(np.uint8)
        temp = temp + 0.12 * rng.standard_normal(temp.shape, dtype=np.float32)
    depth = np.where(np.isfinite(depth_m) & (depth_m < 4.5), np.rint(depth_m * 1000), 0).astype(np.uint16)
    return rgb, depth, sensors.celsius_to_counts(temp.astype(np.float32))


def _truth(
    rig: Rig, poses: list[tuple[F64, F64] | None], params: BoardRecordingParams, stamps: NDArray[np.int64]
) -> Truth:
    local = board_corners_local(params.board, params.square_m)
    n, count = len(poses), len(local)
    cc = np.full((n, count, 2), np.nan, np.float32)
    ct = np.full((n, count, 2), np.nan, np.float32)
    depth = np.full(n, np.nan)
    for i, pose in enumerate(poses):
        if pose is not None:
            pts = pose[1] + local @ pose[0].T
            cc[i] = rig.color.project(pts)[0]
            ct[i] = thermal_lens(rig, params).distort(rig.thermal.project(pts)[0])
            depth[i] = float(rig.color.project(pose[1])[1])
    visible = np.isfinite(depth)
    board_depth = float(np.nanmean(depth))
    return Truth(
        kind="calibration",
        **rig_truth(rig, board_depth),
        color_stamp_ns=stamps,
        extra={"board_visible": visible, "board_depth_m": depth, "corners_color": cc, "corners_thermal": ct},
    )


def write_calibration_recording(
    out_dir: Path, params: BoardRecordingParams, fmt: str = "mcap", overwrite: bool = False
) -> Path:
    """Write a checkerboard recording to ``out_dir / params.recording_id``; returns that directory.

    All three streams share one clock here (the board is held still), so frame ``i`` of each
    stream shows the same pose and ``truth.npz`` indexes them alike.

    Raises:
        SynthError: unknown format, or the poses do not fit in view.
        SynthOutputExistsError: the directory exists and ``overwrite`` is false.
    """
    if fmt not in WRITERS:
        raise SynthError(f"unknown recording format {fmt!r}; choose one of {', '.join(WRITERS)}")
    check_id(params.recording_id, "recording id")
    rig = make_rig(params.scale)
    scene = Scene(SceneVariables("cup", "bowl", 0, "hold"), Phenomena(), 1.0, params.seed)
    statics = (build_static(rig.color, scene, robot=False), build_static(rig.thermal, scene, robot=False))
    sequence: list[tuple[F64, F64] | None] = []
    for placed in board_poses(params, rig, float(rig.color.project(np.zeros(3))[1])):
        sequence += [None] * params.gap_frames + [placed] * params.frames_per_pose
    rng = np.random.default_rng(params.seed + 1)
    stamps, _ = ClockParams(drop_prob=0.0).stamps(len(sequence), params.start_ns, rng)
    with building_dir(out_dir, params.recording_id, overwrite) as tmp:
        rec = tmp / RECORDING_NAMES[fmt].format(trial_id=params.recording_id)
        grid = lens_grid(rig, params)
        writer = ThreadedWriter(WRITERS[fmt](rec, rig.color.model, thermal_model(rig, params), params.topics))
        try:
            for stamp, pose in zip(stamps.tolist(), sequence, strict=True):
                rgb, depth, thermal = _frame_images(rig, statics, pose, params, rng, grid)
                writer.write_color(stamp, rgb)
                if params.depth:
                    writer.write_depth(stamp, depth)
                writer.write_thermal(stamp, thermal)
        finally:
            writer.close()
        (tmp / "calibration.yaml").write_text(yaml.safe_dump(_sidecar(params, rig), sort_keys=False))
        save_truth(tmp / TRUTH_FILE, _truth(rig, sequence, params, stamps))
    return out_dir / params.recording_id


def _sidecar(params: BoardRecordingParams, rig: Rig) -> dict[str, object]:
    """Contents of ``calibration.yaml``: board and cameras."""
    return {
        "recording_id": params.recording_id,
        "kind": "calibration",
        "board": params.board.model_dump(),
        "square_m": params.square_m,
        "color_camera": rig.color.model.model_dump(mode="json"),
        "thermal_camera": thermal_model(rig, params).model_dump(mode="json"),
        "depth": params.depth,
    }


def thermal_model(rig: Rig, params: BoardRecordingParams) -> CameraModel:
    """The thermal camera as its CameraInfo describes it: the rig's pinhole with the lens's k1."""
    if params.thermal_k1 == 0.0:
        return rig.thermal.model
    return rig.thermal.model.model_copy(update={"distortion": [params.thermal_k1, 0.0, 0.0, 0.0, 0.0]})


def thermal_lens(rig: Rig, params: BoardRecordingParams) -> Lens:
    """The true thermal lens."""
    return Lens.from_model(thermal_model(rig, params))


def lens_grid(rig: Rig, params: BoardRecordingParams) -> tuple[NDArray[np.float32], NDArray[np.float32]] | None:
    """``cv2.remap`` grids taking the pinhole thermal image through the lens, or ``None`` without one."""
    if params.thermal_k1 == 0.0:
        return None
    w, h = rig.thermal.size
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = thermal_lens(rig, params).undistort(np.stack([u.ravel(), v.ravel()], 1)).reshape(h, w, 2)
    return pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32)
