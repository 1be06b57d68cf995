"""Simulated renders: the Blender folder layout and the one name ⇄ variables mapping."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwlpd.errors import SynthError
from uwlpd.meta import SimVariables
from uwlpd.meta.vocab import SIM_VOCABULARY
from uwlpd.synth import SimRenderParams, parse_render_folder_name, render_folder_name, write_sim_render
from uwlpd.synth.sim import SCENE_TABLE


def test_parse_the_documented_example() -> None:
    v = parse_render_folder_name("scene10_render_v3_N_NW_low_far_5_6_02_133_True")
    assert (v.scene, v.camera_azimuth, v.background_rotation, v.camera_height, v.camera_distance) == (
        10,
        "N",
        "NW",
        "low",
        "far",
    )
    assert (v.target_texture, v.source_texture, v.reflectivity, v.index_of_refraction, v.liquid_rendered) == (
        5,
        6,
        0.2,
        1.33,
        True,
    )
    assert (v.source, v.target, v.fill, v.trajectory) == SCENE_TABLE[10]
    assert render_folder_name(v) == "scene10_render_v3_N_NW_low_far_5_6_02_133_True"


def _vocab(field: str) -> st.SearchStrategy[str]:
    return st.sampled_from([str(x) for x in SIM_VOCABULARY[field]])


@settings(max_examples=60, deadline=None)
@given(
    scene=st.integers(0, 500),
    az=_vocab("camera_azimuth"),
    bg=_vocab("background_rotation"),
    height=_vocab("camera_height"),
    dist=_vocab("camera_distance"),
    tt=st.integers(1, 7),
    stx=st.integers(1, 7),
    refl=st.sampled_from([0.0, 0.2, 0.5, 1.0]),
    ior=st.sampled_from([1.0, 1.2, 1.33, 1.5]),
    liquid=st.booleans(),
)
def test_folder_names_round_trip(
    scene: int,
    az: str,
    bg: str,
    height: str,
    dist: str,
    tt: int,
    stx: int,
    refl: float,
    ior: float,
    liquid: bool,
) -> None:
    source, target, fill, trajectory = SCENE_TABLE[scene % len(SCENE_TABLE)]
    v = SimVariables(
        source=source,
        target=target,
        fill=fill,
        trajectory=trajectory,
        scene=scene,
        camera_azimuth=az,
        background_rotation=bg,
        camera_height=height,
        camera_distance=dist,
        target_texture=tt,
        source_texture=stx,
        reflectivity=refl,
        index_of_refraction=ior,
        liquid_rendered=liquid,
    )
    assert parse_render_folder_name(render_folder_name(v)) == v


@pytest.mark.parametrize(
    "name",
    [
        "scene10_render_v2_N_NW_low_far_5_6_02_133_True",
        "scene10_render_v3_Q_NW_low_far_5_6_02_133_True",
        "scene10_render_v3_N_NW_low_far_9_6_02_133_True",
        "random",
    ],
)
def test_bad_folder_names_are_errors(name: str) -> None:
    with pytest.raises(SynthError):
        parse_render_folder_name(name)


def test_render_folder_layout(tmp_path: Path) -> None:
    v = parse_render_folder_name("scene10_render_v3_N_NW_high_close_5_6_02_133_True")
    folder = write_sim_render(tmp_path, SimRenderParams(variables=v, frames=40, width=80, height=60))
    assert folder.name == render_folder_name(v)
    assert len(list(folder.glob("data*.png"))) == len(list(folder.glob("ground_truth*.png"))) == 40
    gts = [cv2.imread(str(folder / f"ground_truth{i:04d}.png"), cv2.IMREAD_UNCHANGED) for i in range(40)]
    assert gts[0].shape == (60, 80, 4)
    stack = np.stack(gts)
    b, g, r, a = stack[..., 0], stack[..., 1], stack[..., 2], stack[..., 3]
    assert set(np.unique(a)) <= {0, 127, 255}
    assert r.any() and g.any() and b.any()
    assert np.all((a == 255) <= (b == 255))
    assert np.all((a == 127) <= (g == 255)) and np.all((a == 0) | (r | g | b).astype(bool))
    assert (folder / "lip_loc.csv").read_text().splitlines()[0] == "frame,x_px,y_px,x_m,y_m,z_m"
    rgb = cv2.imread(str(folder / "data0000.png"))
    assert rgb.shape == (60, 80, 3)
