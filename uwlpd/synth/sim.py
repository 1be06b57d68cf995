"""Simulated renders in the original Blender layout, and the one folder-name ⇄ SimVariables mapping.

A render folder, e.g. ``scene10_render_v3_N_NW_low_far_5_6_02_133_True``, holds::

    data%04d.png           RGB frame
    ground_truth%04d.png   RGBA: R = source, G = target, B = all liquid (incl. hidden), each 255
                           where the object alone covers the pixel; alpha = which of them is on
                           top: 0 source, 127 target, 255 liquid (0 where none)
    lip_loc.csv            frame,x_px,y_px,x_m,y_m,z_m: the source's lip in the image and world

Name fields after ``render_v3``: camera azimuth, background rotation, camera height, camera
distance, target texture, source texture, reflectivity x10 (two digits), index of refraction
x100, liquid rendered. The scene number picks the simulation: scene ``n`` is entry ``n % 81`` of
:data:`SCENE_TABLE`, the product source x target x fill x trajectory.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import ConfigDict, Field

from uwlpd.errors import MetadataError, SynthError
from uwlpd.meta import CameraModel, SimVariables, validate_model
from uwlpd.meta.base import ParamsModel
from uwlpd.meta.vocab import SIM_VOCABULARY
from uwlpd.synth import sensors
from uwlpd.synth.camera import Camera, look_at, pinhole
from uwlpd.synth.output import building_dir
from uwlpd.synth.render import build_static, render_view, silhouettes
from uwlpd.synth.scene import Obj, Phenomena, Scene, SceneVariables

U8 = NDArray[np.uint8]

SCENE_TABLE: tuple[tuple[str, str, int, str], ...] = tuple(
    (str(s), str(t), int(f), str(j))
    for s, t, f, j in itertools.product(
        SIM_VOCABULARY["source"],
        SIM_VOCABULARY["target"],
        SIM_VOCABULARY["fill"],
        SIM_VOCABULARY["trajectory"],
    )
)
"""(source, target, fill, trajectory) of each simulation, indexed by ``scene % len(SCENE_TABLE)``."""

_NAME_RE = re.compile(
    r"^scene(?P<scene>\d+)_render_v3_(?P<az>[A-Z]+)_(?P<bg>[A-Z]+)_(?P<height>[a-z]+)_(?P<dist>[a-z]+)_"
    r"(?P<tt>\d+)_(?P<st>\d+)_(?P<refl>\d{2})_(?P<ior>\d+)_(?P<liquid>True|False)$"
)
ALPHA_SOURCE, ALPHA_TARGET, ALPHA_LIQUID = 0, 127, 255
TEXTURE_RGB = (
    (200, 60, 50),
    (60, 140, 70),
    (50, 80, 170),
    (220, 190, 60),
    (150, 150, 155),
    (120, 70, 150),
    (230, 230, 225),
)
"""Base color of textures 1-7."""


def scene_number(source: str, target: str, fill: int, trajectory: str) -> int:
    """The smallest scene number whose simulation has these variables."""
    try:
        return SCENE_TABLE.index((source, target, fill, trajectory))
    except ValueError:
        raise SynthError(f"no simulation with {source=}, {target=}, {fill=}, {trajectory=}") from None


def render_folder_name(variables: SimVariables) -> str:
    """Folder name of a render; inverse of :func:`parse_render_folder_name`.

    Raises:
        SynthError: the scene number does not agree with source/target/fill/trajectory.
    """
    v = variables
    if SCENE_TABLE[v.scene % len(SCENE_TABLE)] != (v.source, v.target, v.fill, v.trajectory):
        raise SynthError(
            f"scene {v.scene} is not the simulation of {v.source}/{v.target}/{v.fill}/{v.trajectory}"
        )
    return (
        f"scene{v.scene}_render_v3_{v.camera_azimuth}_{v.background_rotation}_{v.camera_height}_"
        f"{v.camera_distance}_{v.target_texture}_{v.source_texture}_{round(v.reflectivity * 10):02d}_"
        f"{round(v.index_of_refraction * 100)}_{v.liquid_rendered}"
    )


def parse_render_folder_name(name: str) -> SimVariables:
    """The :class:`SimVariables` of a render folder name (the activity video is not in the name).

    Raises:
        SynthError: the name does not follow the layout, or a field is out of its vocabulary.
    """
    m = _NAME_RE.match(Path(name).name)
    if m is None:
        raise SynthError(
            f"{name!r} is not a render folder name like 'scene10_render_v3_N_NW_low_far_5_6_02_133_True'"
        )
    scene = int(m["scene"])
    source, target, fill, trajectory = SCENE_TABLE[scene % len(SCENE_TABLE)]
    try:
        variables: SimVariables = validate_model(
            SimVariables,
            {
                "source": source,
                "target": target,
                "fill": fill,
                "trajectory": trajectory,
                "scene": scene,
                "camera_azimuth": m["az"],
                "background_rotation": m["bg"],
                "camera_height": m["height"],
                "camera_distance": m["dist"],
                "target_texture": int(m["tt"]),
                "source_texture": int(m["st"]),
                "reflectivity": int(m["refl"]) / 10,
                "index_of_refraction": int(m["ior"]) / 100,
                "liquid_rendered": m["liquid"] == "True",
            },
            f"render folder name {name!r}",
        )
        return variables
    except MetadataError as exc:
        raise SynthError(str(exc)) from None


def random_sim_variables(index: int, seed: int) -> SimVariables:
    """Render ``index`` of a seeded random set."""
    rng = np.random.default_rng([seed, index, 7])

    def pick(field: str) -> str:
        values = SIM_VOCABULARY[field]
        return str(values[int(rng.integers(len(values)))])

    scene = int(rng.integers(len(SCENE_TABLE)))
    source, target, fill, trajectory = SCENE_TABLE[scene]
    return SimVariables(
        source=source,
        target=target,
        fill=fill,
        trajectory=trajectory,
        scene=scene,
        camera_azimuth=pick("camera_azimuth"),
        background_rotation=pick("background_rotation"),
        camera_height=pick("camera_height"),
        camera_distance=pick("camera_distance"),
        target_texture=int(rng.integers(1, 8)),
        source_texture=int(rng.integers(1, 8)),
        reflectivity=float(rng.choice([0.0, 0.2])),
        index_of_refraction=float(rng.choice([1.0, 1.2, 1.33])),
    )


class SimRenderParams(ParamsModel):
    """One simulated render folder."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "synth sim parameters"

    variables: SimVariables
    frames: int = Field(90, ge=1, description="Frames in the sequence.")
    width: int = Field(400, ge=16, description="Image width, px.")
    height: int = Field(300, ge=12, description="Image height, px.")
    seed: int = Field(0, ge=0)


_AZIMUTH_DEG = {name: 45.0 * i for i, name in enumerate(SIM_VOCABULARY["camera_azimuth"])}
_DISTANCE_M = {"close": 0.45, "medium": 0.65, "far": 0.85}


def sim_camera(variables: SimVariables, width: int, height: int) -> Camera:
    """The camera of a render: on a circle around the target, looking down 45° (high) or level (low)."""
    az = np.deg2rad(_AZIMUTH_DEG[variables.camera_azimuth])
    dist = _DISTANCE_M[variables.camera_distance]
    elev = np.deg2rad(45.0 if variables.camera_height == "high" else 4.0)
    aim = np.array([0.0, 0.0, 0.08])
    horiz = np.array([-np.sin(az), -np.cos(az), 0.0])
    position = aim + dist * (np.cos(elev) * horiz + np.array([0.0, 0.0, np.sin(elev)]))
    model: CameraModel = pinhole(width, height, 55.0, (0.0, 0.0))
    return Camera(model, look_at(position, aim), position)


def _ground_truth(camera: Camera, scene: Scene, t_s: float) -> U8:
    src, tgt, liq = silhouettes(camera, scene, scene.state(t_s))
    out = np.zeros((*src.shape, 4), np.uint8)
    out[..., 0] = np.where(np.isfinite(src), 255, 0)
    out[..., 1] = np.where(np.isfinite(tgt), 255, 0)
    out[..., 2] = np.where(np.isfinite(liq), 255, 0)
    top = np.argmin(np.stack([src, tgt, liq]), axis=0)
    alpha = np.array([ALPHA_SOURCE, ALPHA_TARGET, ALPHA_LIQUID], np.uint8)[top]
    out[..., 3] = np.where(np.isfinite(np.minimum(np.minimum(src, tgt), liq)), alpha, 0)
    return out


def write_sim_render(out_dir: Path, params: SimRenderParams, overwrite: bool = False) -> Path:
    """Write one render folder under ``out_dir``; returns its path (named by :func:`render_folder_name`).

    With ``liquid_rendered`` false the color frames show no liquid; the ground truth still does.

    Raises:
        SynthError: the scene number and the variables disagree.
        SynthOutputExistsError: the folder exists and ``overwrite`` is false.
    """
    v = params.variables
    name = render_folder_name(v)
    scene = Scene(
        SceneVariables(v.source, v.target, v.fill, v.trajectory),
        Phenomena(noise=False),
        params.frames / 30.0,
        params.seed,
    )
    camera = sim_camera(v, params.width, params.height)
    static = build_static(camera, scene, robot=False)
    lut = _texture_lut(scene, v)
    rows = ["frame,x_px,y_px,x_m,y_m,z_m"]
    with building_dir(out_dir, name, overwrite) as tmp:
        for i in range(params.frames):
            state = scene.state(i / 30.0)
            view = render_view(camera, static, scene, state)
            if not v.liquid_rendered:
                view.liquid_t[:] = np.inf
            refraction = 12.0 * (v.index_of_refraction - 1.0)
            rgb = sensors.color_image(
                view, static, lut, None, refraction_px=refraction, glint=140.0 * v.reflectivity
            )
            cv2.imwrite(str(tmp / f"data{i:04d}.png"), rgb[..., ::-1])
            gt = _ground_truth(camera, scene, i / 30.0)
            cv2.imwrite(str(tmp / f"ground_truth{i:04d}.png"), gt[..., [2, 1, 0, 3]])
            lip = scene.lip_m(state.tilt_deg)
            px, _ = camera.project(lip)
            rows.append(f"{i},{px[0]:.2f},{px[1]:.2f},{lip[0]:.5f},{lip[1]:.5f},{lip[2]:.5f}")
        (tmp / "lip_loc.csv").write_text("\n".join(rows) + "\n")
    return out_dir / name


def _texture_lut(scene: Scene, v: SimVariables) -> NDArray[np.float32]:
    """Color table with the render's source and target textures."""
    lut = sensors.color_lut(scene)
    lut[Obj.TARGET_OUT] = TEXTURE_RGB[v.target_texture - 1]
    lut[Obj.TARGET_IN] = np.array(TEXTURE_RGB[v.target_texture - 1]) * 0.85
    lut[Obj.SOURCE] = TEXTURE_RGB[v.source_texture - 1]
    lut[Obj.LID] = np.array(TEXTURE_RGB[v.source_texture - 1]) * 0.8
    return lut
