"""Precision-recall with slack: hand-worked 8x8 cases, equality with the brute force, AUC."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from uwlpd.errors import EvaluationError, ShapeError
from uwlpd.evaluation import (
    PRCounts,
    PRCurve,
    default_thresholds,
    pr_auc,
    precision_recall,
    precision_recall_bruteforce,
    precision_recall_curves,
    threshold_codes,
)

THRESHOLDS = [0.5, 0.75, 0.95]


def eight_by_eight() -> tuple[np.ndarray, np.ndarray]:
    """Truth: a 2x2 block at rows 2-3, cols 2-3, and a lone pixel at (7, 0) -> 5 true pixels.

    Scores (all other pixels 0):
        (2, 2) 0.9  on the truth                 Chebyshev distance 0
        (2, 5) 0.8  nearest truth (2, 3)         distance 2
        (6, 6) 0.7  nearest truth (3, 3)         distance 3
        (4, 4) 0.6  nearest truth (3, 3)         distance 1
    """
    truth = np.zeros((8, 8), np.uint8)
    truth[2:4, 2:4] = 1
    truth[7, 0] = 1
    pred = np.zeros((8, 8), np.float32)
    pred[2, 2], pred[2, 5], pred[6, 6], pred[4, 4] = 0.9, 0.8, 0.7, 0.6
    return pred, truth


# Per slack, precision and recall at thresholds 0.5, 0.75, 0.95.
#  t = 0.5: positives (2,2) (2,5) (6,6) (4,4) = 4.
#    slack 0: correct = (2,2) -> 1/4; found = (2,2) -> 1/5.
#    slack 1: correct = (2,2), (4,4) -> 2/4; found: (2,2) is within 1 of all four block pixels,
#             (7,0) has no positive within 1 -> 4/5.
#    slack 2: correct = (2,2), (4,4), (2,5) -> 3/4; (7,0)'s nearest positive (4,4) is 4 away -> 4/5.
#  t = 0.75: positives (2,2) (2,5) = 2.
#    slack 0: 1/2, 1/5.   slack 1: (2,5) is 2 away -> 1/2, 4/5.   slack 2: 2/2, 4/5.
#  t = 0.95: no positives -> precision 1 (convention), recall 0.
EXPECTED = {
    0: ([1 / 4, 1 / 2, 1.0], [1 / 5, 1 / 5, 0.0]),
    1: ([2 / 4, 1 / 2, 1.0], [4 / 5, 4 / 5, 0.0]),
    2: ([3 / 4, 2 / 2, 1.0], [4 / 5, 4 / 5, 0.0]),
}


@pytest.mark.parametrize("slack", [0, 1, 2])
def test_hand_worked_8x8(slack: int) -> None:
    pred, truth = eight_by_eight()
    curve = precision_recall(pred, truth, slack, THRESHOLDS)
    precision, recall = EXPECTED[slack]
    np.testing.assert_allclose(curve.precision, precision)
    np.testing.assert_allclose(curve.recall, recall)
    assert curve.true_px == 5 and curve.slack_px == slack
    brute = precision_recall_bruteforce(pred, truth, slack, THRESHOLDS)
    np.testing.assert_allclose(brute.precision, precision)
    np.testing.assert_allclose(brute.recall, recall)


def test_slack_is_chebyshev_square() -> None:
    # A prediction diagonally 2 away is within slack 2 (square), though its Euclidean distance is 2.83.
    truth = np.zeros((8, 8), np.uint8)
    truth[3, 3] = 1
    pred = np.zeros((8, 8))
    pred[5, 5] = 1.0
    assert precision_recall(pred, truth, 2, [0.5]).precision[0] == 1.0
    assert precision_recall(pred, truth, 1, [0.5]).precision[0] == 0.0


def test_frames_do_not_see_each_other() -> None:
    truth = np.zeros((2, 8, 8), np.uint8)
    truth[0, 7, 3] = 1  # bottom row of frame 0
    pred = np.zeros((2, 8, 8))
    pred[1, 0, 3] = 1.0  # top row of frame 1: adjacent only if frames were stacked
    c = precision_recall(pred, truth, 1, [0.5])
    assert c.precision[0] == 0.0 and c.recall[0] == 0.0


def test_no_truth_gives_nan_recall() -> None:
    c = precision_recall(np.ones((4, 4)), np.zeros((4, 4)), 1, [0.5])
    assert c.precision[0] == 0.0 and np.isnan(c.recall[0]) and np.isnan(pr_auc(c))


@st.composite
def masks(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, int, np.ndarray | None]:
    shape = draw(st.tuples(st.integers(1, 3), st.integers(1, 12), st.integers(1, 12)))
    # Scores on a 0.05 grid hit the default thresholds exactly; some fall outside [0, 1].
    grid = draw(st.booleans())
    if grid:
        on_grid = st.integers(-2, 22).map(lambda i: np.float32(i / 20))
        pred = draw(hnp.arrays(np.float32, shape, elements=on_grid))
    else:
        pred = draw(hnp.arrays(np.float32, shape, elements=st.floats(0, 1, width=32)))
    truth = draw(hnp.arrays(np.uint8, shape, elements=st.integers(0, 1)))
    slack = draw(st.integers(0, 4))
    custom = draw(st.booleans())
    chosen = draw(st.sets(st.floats(-0.5, 1.5), min_size=1, max_size=8))
    thresholds = np.array(sorted(chosen)) if custom else None
    return pred, truth, slack, thresholds


@settings(max_examples=150, deadline=None)
@given(masks())
def test_equals_bruteforce(case: tuple[np.ndarray, np.ndarray, int, np.ndarray | None]) -> None:
    pred, truth, slack, thresholds = case
    fast = precision_recall(pred, truth, slack, thresholds)
    brute = precision_recall_bruteforce(pred, truth, slack, default_thresholds() if thresholds is None
                                        else thresholds)
    np.testing.assert_array_equal(fast.precision, brute.precision)
    np.testing.assert_array_equal(fast.recall, brute.recall)


def test_codes_exact_at_threshold_values() -> None:
    t = default_thresholds()
    values = np.concatenate([t, np.nextafter(t, -np.inf), np.nextafter(t, np.inf), [-0.0]]).astype(np.float32)
    values = values[(values >= 0) & (values <= 1)]
    expected = (values[:, None].astype(np.float64) >= t[None, :]).sum(axis=1)
    np.testing.assert_array_equal(threshold_codes(values, t), expected)


def test_counts_are_additive() -> None:
    rng = np.random.default_rng(1)
    pred, truth = rng.random((4, 20, 30)), rng.random((4, 20, 30)) < 0.1
    counts = PRCounts(default_thresholds(), (0, 2))
    counts.update(pred[:1], truth[:1])
    counts.update(pred[1:], truth[1:])
    whole = precision_recall_curves(pred, truth, (0, 2))
    for s in (0, 2):
        np.testing.assert_array_equal(counts.curve(s).precision, whole[s].precision)
        np.testing.assert_array_equal(counts.curve(s).recall, whole[s].recall)


def test_auc_by_hand() -> None:
    # Highest threshold first: (recall 0.5, precision 1) held back to recall 0, then to (1, 0.5):
    # 0.5 * 1 + 0.5 * (1 + 0.5) / 2 = 0.875.
    c = PRCurve(np.array([0.0, 0.5]), np.array([0.5, 1.0]), np.array([1.0, 0.5]), 0, 2)
    assert pr_auc(c) == pytest.approx(0.875)
    perfect = precision_recall(np.eye(8), np.eye(8), 0)
    assert pr_auc(perfect) == pytest.approx(1.0)


def test_bad_arguments() -> None:
    with pytest.raises(ShapeError):
        precision_recall(np.zeros((4, 4)), np.zeros((4, 5)))
    with pytest.raises(EvaluationError):
        precision_recall(np.zeros((4, 4)), np.zeros((4, 4)), -1)
    with pytest.raises(EvaluationError):
        precision_recall(np.zeros((4, 4)), np.zeros((4, 4)), 0, [0.5, 0.2])
    with pytest.raises(ShapeError):
        precision_recall(np.full((4, 4), np.nan), np.zeros((4, 4)))
