"""Registration: the affine warp, and registration at each pixel's depth with occlusion."""

from __future__ import annotations

import numpy as np
import pytest

from uwlpd.calib.fit import ThermalMap
from uwlpd.calib.register import BoxRegistration, parallax_reach_px, register, valid_mask

IDENTITY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
SHIFT = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]])


def hot_spot(x: int, y: int, shape: tuple[int, int] = (40, 40)) -> np.ndarray:
    frame = np.full(shape, 1000, np.uint16)
    frame[y, x] = 5000
    return frame


def test_register_applies_the_affine_and_valid_marks_the_view() -> None:
    out = register(hot_spot(10, 20), SHIFT, (40, 40))
    assert out.dtype == np.uint16 and np.argwhere(out == 5000).tolist() == [[18, 13]]
    valid = valid_mask(SHIFT, (40, 40), (40, 40))
    # color = thermal + (3, -2): the first 3 columns and the last 2 rows are outside the view
    assert not valid[:, :3].any() and valid[:38, 3:].all() and not valid[38:].any()


def test_register_box_undoes_the_parallax() -> None:
    """Parallax (0, -10) px m at reference 1 m: a point at 0.5 m sits 10 px higher in color."""
    thermal_map = ThermalMap(IDENTITY, np.array([0.0, -10.0]), 1.0)
    depth = np.full((40, 40), 500, np.uint16)
    found = BoxRegistration(hot_spot(20, 25), depth, thermal_map, (0, 0, 40, 40))
    assert np.argwhere(found.values == 5000).tolist() == [[15, 20]]
    everything = np.ones((40, 40), bool)
    assert not found.hidden(everything).any() and not found.behind_unread(everything).any()
    # at the reference depth, and where there is no reading, the affine alone
    for depth_mm in (1000, 0):
        flat = np.full((40, 40), depth_mm, np.uint16)
        values = BoxRegistration(hot_spot(20, 25), flat, thermal_map, (0, 0, 40, 40)).values
        assert np.argwhere(values == 5000).tolist() == [[25, 20]]
    # a box is the same part of the whole
    part = BoxRegistration(hot_spot(20, 25), depth, thermal_map, (10, 5, 30, 35)).values
    assert np.argwhere(part == 5000).tolist() == [[10, 10]]


def test_register_box_marks_what_the_thermal_camera_cannot_see() -> None:
    """Rows 10-19 are a near object (0.5 m): its thermal image lies 10 rows lower, over the far
    points of rows 20-29, which the thermal camera therefore cannot see."""
    thermal_map = ThermalMap(IDENTITY, np.array([0.0, -10.0]), 1.0)
    depth = np.full((40, 40), 2000, np.uint16)
    depth[10:20] = 500
    found = BoxRegistration(hot_spot(0, 0), depth, thermal_map, (0, 0, 40, 40))
    everything = np.ones((40, 40), bool)
    hidden, behind_unread = found.hidden(everything), found.behind_unread(everything)
    # far rows (1/2 - 1 = -0.5) sample 5 rows higher: rows 25-34 land on the object's 20-29
    assert not hidden[:23].any() and hidden[25:35].all() and not hidden[37:].any()
    assert not behind_unread.any()
    # a wide region without a reading stands at the reference depth: the far points behind it
    # are uncertain, not hidden; a single missing reading hides nothing
    depth[10:20] = 0
    depth[35, 35] = 0
    found = BoxRegistration(hot_spot(0, 0), depth, thermal_map, (0, 0, 40, 40))
    hidden, behind_unread = found.hidden(everything), found.behind_unread(everything)
    assert not hidden.any()
    # rows 20-24 land on the region's rows 15-19 (the region itself is no point)
    assert behind_unread[20:25].all() and not behind_unread[:20].any() and not behind_unread[27:].any()
    # only the points asked about are decided
    rows = np.zeros((40, 40), bool)
    rows[22] = True
    assert (found.behind_unread(rows) == rows).all() and not found.hidden(rows).any()


def test_register_box_needs_parallax_and_reach() -> None:
    with pytest.raises(ValueError, match="parallax"):
        BoxRegistration(hot_spot(1, 1), np.zeros((40, 40), np.uint16), ThermalMap(IDENTITY), (0, 0, 4, 4))
    thermal_map = ThermalMap(IDENTITY, np.array([3.0, -4.0]), 1.0)  # |s| = 5 px m
    depth = np.array([[500, 2000, 0]], np.uint16)  # 1/z - 1 = 1 and -0.5; far points at most 1
    assert parallax_reach_px(depth, thermal_map) == 5
    assert parallax_reach_px(np.array([[250, 0]], np.uint16), thermal_map) == 15
    assert parallax_reach_px(np.zeros((2, 2), np.uint16), thermal_map) == 0
    assert parallax_reach_px(depth, ThermalMap(IDENTITY)) == 0


def test_thermal_map_needs_parallax_and_depth_together() -> None:
    with pytest.raises(ValueError, match="together"):
        ThermalMap(IDENTITY, np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="positive"):
        ThermalMap(IDENTITY, np.array([1.0, 2.0]), 0.0)
    shifted = ThermalMap(IDENTITY, np.array([0.0, -10.0]), 1.0).affine_at(0.5)
    np.testing.assert_allclose(shifted, [[1, 0, 0], [0, 1, -10]])
