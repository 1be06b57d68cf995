"""Synchronisation on the color clock: ``nearest`` and ``synchronise`` on hand-made stamps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwlpd.errors import RecordingError
from uwlpd.meta.trial import Quality
from uwlpd.recordings import ImageStream, Recording
from uwlpd.recordings.sync import frame_period_ns, nearest, synchronise

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
PERIOD = 30 * MS


def _stream(role: str, stamps_ms: list[float]) -> ImageStream:
    stamps = np.array([T0 + round(t * MS) for t in stamps_ms], np.int64)
    shape = (len(stamps), 1, 1, 3) if role == "color" else (len(stamps), 1, 1)
    dtype = np.uint8 if role == "color" else np.uint16
    return ImageStream(role, f"/{role}", "test", stamps, np.zeros(shape, dtype))


def _recording(color_ms: list[float], depth_ms: list[float], thermal_ms: list[float]) -> Recording:
    streams = {
        "color": _stream("color", color_ms),
        "depth": _stream("depth", depth_ms),
        "thermal": _stream("thermal", thermal_ms),
    }
    return Recording("hand-made", "test", streams)


# 30 ms color period. Color frame 3 (90 ms) is dropped; depth is 2 ms late (3 ms at 180 ms) and
# its frame 5 (152 ms) is missing; thermal is 11 ms late and complete.
COLOR_MS = [0, 30, 60, 120, 150, 180, 210]
DEPTH_MS = [2, 32, 62, 92, 122, 183, 212]
THERMAL_MS = [11, 41, 71, 101, 131, 161, 191, 221]


def _ns(ms: list[float]) -> list[int]:
    return [T0 + round(t * MS) for t in ms]


# --- nearest -----------------------------------------------------------------------------


def test_nearest_by_hand() -> None:
    stamps = np.array([0, 10, 20], np.int64)
    reference = np.array([-5, 0, 4, 5, 6, 10, 14, 15, 16, 20, 100], np.int64)
    index, residual = nearest(reference, stamps)
    assert index.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2]
    assert residual.tolist() == [5, 0, 4, 5, 4, 0, 4, 5, 4, 0, 80]


def test_nearest_ties_go_to_the_earlier_stamp() -> None:
    index, residual = nearest(np.array([T0 + 5 * MS]), np.array([T0, T0 + 10 * MS]))
    assert index.tolist() == [0] and residual.tolist() == [5 * MS]


def test_nearest_with_one_stamp() -> None:
    index, residual = nearest(np.array([-3, 7, 50], np.int64), np.array([7], np.int64))
    assert index.tolist() == [0, 0, 0] and residual.tolist() == [10, 0, 43]


def test_nearest_keeps_nanoseconds_at_epoch_scale() -> None:
    """Stamps near 1.7e18 ns differ by 1 ns; float64 could not tell them apart."""
    stamps = np.array([T0, T0 + 3], np.int64)
    index, residual = nearest(np.array([T0 + 1, T0 + 2], np.int64), stamps)
    assert index.tolist() == [0, 1] and residual.tolist() == [1, 1]


@settings(max_examples=60, deadline=None)
@given(
    reference=st.lists(st.integers(-1000, 1000), min_size=1, max_size=20),
    stamps=st.lists(st.integers(-1000, 1000), min_size=1, max_size=20, unique=True),
)
def test_nearest_matches_brute_force(reference: list[int], stamps: list[int]) -> None:
    ref = np.sort(np.array(reference, np.int64))
    st_ = np.sort(np.array(stamps, np.int64))
    index, residual = nearest(ref, st_)
    for r, i, d in zip(ref, index, residual, strict=True):
        distances = np.abs(st_ - r)
        assert d == distances.min()
        assert i == int(np.flatnonzero(distances == distances.min())[0])  # the earliest of the nearest


# --- synchronise -------------------------------------------------------------------------


def test_frame_period_is_the_median_gap() -> None:
    assert frame_period_ns(np.array(_ns(COLOR_MS))) == PERIOD
    with pytest.raises(RecordingError, match="at least 2 frames"):
        frame_period_ns(np.array([T0]))


def test_synchronise_by_hand() -> None:
    """Default tolerance: half the 30 ms period, 15 ms.

    Color 150 ms: nearest depth is 122 ms (28 ms away) → left out, one unmatched depth. Thermal
    matches every color frame at 11 ms; the dropped color frame (a 60 ms gap) counts once.
    """
    result = synchronise(_recording(COLOR_MS, DEPTH_MS, THERMAL_MS))
    assert result.time_ns.tolist() == _ns([0, 30, 60, 120, 180, 210])
    assert result.color.tolist() == [0, 1, 2, 3, 5, 6]
    assert result.depth.tolist() == [0, 1, 2, 4, 5, 6]
    assert result.thermal.tolist() == [0, 1, 2, 4, 6, 7]
    for array in (result.time_ns, result.color, result.depth, result.thermal):
        assert array.dtype == np.int64
    assert result.quality == Quality(
        frames=6,
        dropped_color=1,
        unmatched_depth=1,
        unmatched_thermal=0,
        max_residual_depth_ns=3 * MS,
        max_residual_thermal_ns=11 * MS,
    )
    assert result.quality.valid_fraction is None and result.quality.onset_frame is None


def test_wider_tolerance_keeps_the_frame_without_its_own_depth() -> None:
    """At 30 ms, color 150 ms takes depth 122 ms (index 4, also used by color 120 ms)."""
    result = synchronise(_recording(COLOR_MS, DEPTH_MS, THERMAL_MS), tolerance_ns=30 * MS)
    assert result.color.tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert result.depth.tolist() == [0, 1, 2, 4, 4, 5, 6]
    assert result.thermal.tolist() == [0, 1, 2, 4, 5, 6, 7]
    assert result.quality == Quality(
        frames=7,
        dropped_color=1,
        unmatched_depth=0,
        unmatched_thermal=0,
        max_residual_depth_ns=28 * MS,
        max_residual_thermal_ns=11 * MS,
    )


def test_tolerance_is_inclusive() -> None:
    """Thermal is exactly 11 ms off: kept at 11 ms, every frame lost at 11 ms - 1 ns."""
    rec = _recording(COLOR_MS, DEPTH_MS, THERMAL_MS)
    assert synchronise(rec, tolerance_ns=11 * MS).quality.frames == 6
    with pytest.raises(
        RecordingError, match="hand-made: no color frame has both a depth and a thermal frame"
    ):
        synchronise(rec, tolerance_ns=11 * MS - 1)


def test_tighter_tolerance_counts_unmatched_frames() -> None:
    """Thermal 2 ms late everywhere; at 2.5 ms the 3 ms depth match of color 180 ms is lost too."""
    thermal = [t - 9 for t in THERMAL_MS]
    result = synchronise(_recording(COLOR_MS, DEPTH_MS, thermal), tolerance_ns=int(2.5 * MS))
    assert result.color.tolist() == [0, 1, 2, 3, 6]
    assert result.depth.tolist() == [0, 1, 2, 4, 6]
    assert result.thermal.tolist() == [0, 1, 2, 4, 7]
    assert result.quality == Quality(
        frames=5,
        dropped_color=1,
        unmatched_depth=2,
        unmatched_thermal=0,
        max_residual_depth_ns=2 * MS,
        max_residual_thermal_ns=2 * MS,
    )


def test_unmatched_thermal_and_several_dropped_color_frames() -> None:
    """Color gaps of 2 and 3 periods (median gap still 30 ms) drop 1 + 2 frames; no thermal near 150 ms."""
    color = [0, 30, 90, 120, 150, 180, 270, 300]
    thermal = [1, 31, 91, 121, 181, 271, 301]
    depth = [0, 30, 60, 90, 120, 150, 180, 210, 240, 270, 300]
    result = synchronise(_recording(color, depth, thermal))
    assert result.time_ns.tolist() == _ns([0, 30, 90, 120, 180, 270, 300])
    assert result.color.tolist() == [0, 1, 2, 3, 5, 6, 7]
    assert result.thermal.tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert result.depth.tolist() == [0, 1, 3, 4, 6, 9, 10]
    assert result.quality == Quality(
        frames=7,
        dropped_color=3,
        unmatched_depth=0,
        unmatched_thermal=1,
        max_residual_depth_ns=0,
        max_residual_thermal_ns=1 * MS,
    )


def test_clocks_that_never_match_are_an_error() -> None:
    """Thermal on another clock (1 s later than everything else)."""
    rec = _recording(COLOR_MS, DEPTH_MS, [t + 1000 for t in THERMAL_MS])
    with pytest.raises(RecordingError, match=r"within 15.0 ms; are the clocks of the streams the same\?"):
        synchronise(rec)


def test_one_color_frame_is_not_enough() -> None:
    with pytest.raises(RecordingError, match="at least 2 frames"):
        synchronise(_recording([0], [0], [0]))


def test_reindexed_gathers_lazily_and_ranges_are_views() -> None:
    from uwlpd.recordings.sync import Reindexed, reindexed

    frames = np.arange(5 * 2 * 3).reshape(5, 2, 3)
    index = np.array([0, 1, 1, 3, 4])
    lazy = reindexed(frames, index)
    assert isinstance(lazy, Reindexed) and lazy.shape == (5, 2, 3) and len(lazy) == 5
    np.testing.assert_array_equal(np.asarray(lazy), frames[index])
    np.testing.assert_array_equal(lazy[1:4], frames[index[1:4]])
    np.testing.assert_array_equal(lazy[2], frames[1])
    np.testing.assert_array_equal(lazy[np.array([4, 0])], frames[[4, 0]])
    np.testing.assert_array_equal(lazy[1:3, 1], frames[index[1:3]][:, 1])
    np.testing.assert_array_equal(lazy[3, 0], frames[3, 0])
    assert [f.tolist() for f in lazy] == [frames[i].tolist() for i in index]
    view = reindexed(frames, np.array([1, 2, 3]))
    assert isinstance(view, np.ndarray) and np.shares_memory(view, frames)
