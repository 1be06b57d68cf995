"""Precision and recall with slack, for every threshold at once, in time linear in pixels.

Slack neighbourhood: a pixel ``q`` lies *within n pixels* of ``p`` when their Chebyshev distance
``max(|dy|, |dx|)`` is at most ``n``, i.e. ``q`` is in the ``(2n+1) x (2n+1)`` square centred on
``p``, clipped at the image border. Frames never see into each other.

For a threshold ``t`` the predicted positives are ``pred >= t``. A predicted positive is
*correct* when a true liquid pixel lies within ``n`` pixels (it lies on the truth dilated by the
square); a true liquid pixel is *found* when a predicted positive lies within ``n`` pixels (the
square max-filter of ``pred`` is ``>= t`` there). So::

    precision(t) = #{pred >= t and dilate(truth)} / #{pred >= t}
    recall(t)    = #{truth and maxfilter(pred) >= t} / #{truth}

Each pixel's score is turned once into a code, the number of thresholds it reaches; a max-filter
commutes with that monotone code, so the three counts for every threshold come from histograms of
codes (over all pixels, over the dilated truth, over the truth) and reverse cumulative sums.
Conventions: precision is 1 where nothing is predicted positive; recall is NaN where there is no
true liquid at all.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from uwlpd.errors import EvaluationError, ShapeError

DEFAULT_SLACKS_PX = (0, 1, 2, 4, 8)
"""Slack values the CLI reports by default (pixels)."""

FloatArray = npt.NDArray[np.float64]


def default_thresholds(count: int = 101) -> FloatArray:
    """``count`` evenly spaced thresholds from 0 to 1 inclusive (float64)."""
    if count < 2:
        raise EvaluationError(f"need at least 2 thresholds, got {count}")
    return np.linspace(0.0, 1.0, count)


@dataclass(frozen=True)
class PRCurve:
    """Precision and recall at each threshold.

    Attributes:
        thresholds: (K,) float64, increasing.
        precision: (K,) float64 in [0, 1].
        recall: (K,) float64 in [0, 1], NaN when there is no true liquid.
        slack_px: the slack the counts were made with.
        true_px: number of true liquid pixels.
    """

    thresholds: FloatArray
    precision: FloatArray
    recall: FloatArray
    slack_px: int
    true_px: int


def _check_thresholds(thresholds: npt.ArrayLike | None) -> FloatArray:
    t = default_thresholds() if thresholds is None else np.asarray(thresholds, dtype=np.float64)
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)):
        raise EvaluationError(f"thresholds must be a 1-D array of finite numbers, got shape {t.shape}")
    if np.any(np.diff(t) <= 0):
        raise EvaluationError("thresholds must be strictly increasing")
    if t.size > 65534:
        raise EvaluationError(f"at most 65534 thresholds, got {t.size}")
    return t


def _as_frames(pred: npt.ArrayLike, truth: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(N,H,W) float32 scores and (N,H,W) uint8 0/1 truth from (H,W) or (..., H, W) inputs."""
    p = np.asarray(pred)
    y = np.asarray(truth)
    if p.shape != y.shape or p.ndim < 2:
        raise ShapeError(f"pred and truth must have the same shape (..., H, W); got {p.shape} and {y.shape}")
    p = p.reshape((-1, *p.shape[-2:])).astype(np.float32, copy=False)
    if np.isnan(p).any():
        raise ShapeError("pred contains NaN")
    y = (y.reshape((-1, *y.shape[-2:])) != 0).astype(np.uint8)
    return np.ascontiguousarray(p), np.ascontiguousarray(y)


def threshold_codes(pred: np.ndarray, thresholds: FloatArray) -> np.ndarray:
    """How many thresholds each score reaches: ``code = #{j : pred >= thresholds[j]}``.

    Scores in [0, 1] against thresholds in [0, 1] take a table look-up on the float32 bit
    pattern (exact, ~3 ns a pixel); anything else a binary search.

    Args:
        pred: (..., H, W) float32 scores.
        thresholds: (K,) float64, strictly increasing.

    Returns:
        Codes of ``pred``'s shape, uint8 when ``K < 255`` else uint16; ``pred >= thresholds[j]``
        exactly when ``code > j``.
    """
    dtype = np.uint8 if thresholds.size < 255 else np.uint16
    t32 = _round_up_f32(thresholds)
    table = _bucket_table(t32.tobytes()) if t32[0] >= 0 and t32[-1] <= 1 else None
    out = np.empty(pred.shape, dtype)
    flat_in, flat_out = pred.reshape(-1), out.reshape(-1)
    block = 1 << 17
    for start in range(0, flat_in.size, block):
        v = flat_in[start:start + block]
        if table is not None and v.min() >= 0 and v.max() <= 1:
            bucket = (v.view(np.uint32) >> _SHIFT) & _SIGNLESS  # & drops the sign of -0.0
            code = np.take(table[0], bucket)
            code += np.take(table[1], bucket) <= v
            flat_out[start:start + block] = code
        else:
            flat_out[start:start + block] = np.searchsorted(t32, v, side="right")
    return out


_SHIFT = 12
_SIGNLESS = np.uint32(0x7FFFFFFF >> _SHIFT)


def _round_up_f32(thresholds: FloatArray) -> np.ndarray:
    """Thresholds as float32, rounded up: for float32 ``v``, ``v >= t`` iff ``v >= result``."""
    t32 = thresholds.astype(np.float32)
    low = t32.astype(np.float64) < thresholds
    t32[low] = np.nextafter(t32[low], np.float32(np.inf))
    return t32


@functools.lru_cache(maxsize=8)
def _bucket_table(t32_bytes: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """Per bucket of float32 bit patterns in [0, 1] (their top bits): the code of the bucket's
    lowest value, and the one threshold inside the bucket (+inf if none). ``None`` when some
    bucket holds two thresholds (spacing finer than ~2.4e-4)."""
    t32 = np.frombuffer(t32_bytes, np.float32)
    starts = np.arange((0x3F800000 >> _SHIFT) + 1, dtype=np.uint32) << _SHIFT
    low = np.searchsorted(t32, starts.view(np.float32), side="right")
    high = np.searchsorted(t32, (starts + np.uint32((1 << _SHIFT) - 1)).view(np.float32), side="right")
    if np.any(high - low > 1):
        return None
    dtype = np.uint8 if t32.size < 255 else np.uint16
    inside = np.append(t32, np.float32(np.inf)).astype(np.float32)[low]
    return low.astype(dtype), inside


def _square(slack_px: int) -> np.ndarray:
    return np.ones((2 * slack_px + 1, 2 * slack_px + 1), np.uint8)


def _hist(codes: np.ndarray, n_codes: int, mask: np.ndarray | None = None) -> npt.NDArray[np.int64]:
    """Histogram of one frame's codes (optionally over ``mask`` != 0), as int64 counts."""
    h = cv2.calcHist([codes], [0], mask, [n_codes], [0, n_codes])
    return np.rint(h.ravel()).astype(np.int64)


@dataclass
class PRCounts:
    """Additive per-threshold counts; add frames with :meth:`update`, read curves with :meth:`curve`.

    Attributes:
        thresholds: (K,) float64. slacks_px: the slacks counted.
        positive: (K+1,) histogram of codes over all pixels.
        correct: per slack, (K+1,) histogram of codes over the dilated truth.
        found: per slack, (K+1,) histogram of max-filtered codes over the truth.
        true_px: number of true liquid pixels.
    """

    thresholds: FloatArray
    slacks_px: tuple[int, ...]
    positive: npt.NDArray[np.int64] = field(init=False)
    correct: dict[int, npt.NDArray[np.int64]] = field(init=False)
    found: dict[int, npt.NDArray[np.int64]] = field(init=False)
    true_px: int = 0

    def __post_init__(self) -> None:
        self.thresholds = _check_thresholds(self.thresholds)
        if any(int(s) != s or s < 0 for s in self.slacks_px):
            raise EvaluationError(f"slacks must be integers >= 0 (pixels), got {self.slacks_px}")
        self.slacks_px = tuple(int(s) for s in self.slacks_px)
        n = self.thresholds.size + 1
        self.positive = np.zeros(n, np.int64)
        self.correct = {s: np.zeros(n, np.int64) for s in self.slacks_px}
        self.found = {s: np.zeros(n, np.int64) for s in self.slacks_px}

    def update(self, pred: npt.ArrayLike, truth: npt.ArrayLike) -> None:
        """Count frames.

        Args:
            pred: (H, W) or (..., H, W) scores, higher = more likely liquid.
            truth: same shape, nonzero = liquid.
        """
        p, y = _as_frames(pred, truth)
        codes = threshold_codes(p, self.thresholds)
        n = self.thresholds.size + 1
        self.positive += _hist(codes.reshape(-1, codes.shape[-1]), n)
        self.true_px += int(np.count_nonzero(y))
        kernels = {s: _square(s) for s in self.slacks_px}
        margin = max(self.slacks_px)
        for code, true in zip(codes, y, strict=True):
            x, y0, w, h = cv2.boundingRect(true)
            if w == 0:
                continue  # no liquid: nothing is near truth, nothing to find
            rows = slice(max(y0 - margin, 0), y0 + h + margin)
            cols = slice(max(x - margin, 0), x + w + margin)
            code_roi, true_roi = code[rows, cols], true[rows, cols]
            for s, kernel in kernels.items():
                near_truth = cv2.dilate(true_roi, kernel) if s else true_roi
                best_near = cv2.dilate(code_roi, kernel) if s else code_roi
                self.correct[s] += _hist(code_roi, n, near_truth)
                self.found[s] += _hist(best_near, n, true_roi)

    def curve(self, slack_px: int) -> PRCurve:
        """The PR curve at one of the counted slacks."""
        if slack_px not in self.correct:
            raise EvaluationError(f"slack {slack_px} was not counted; counted: {self.slacks_px}")
        positive = _reached(self.positive)
        correct = _reached(self.correct[slack_px])
        found = _reached(self.found[slack_px])
        with np.errstate(invalid="ignore", divide="ignore"):
            precision = np.where(positive > 0, correct / np.maximum(positive, 1), 1.0)
            recall = found / self.true_px if self.true_px else np.full(found.shape, np.nan)
        return PRCurve(self.thresholds, precision.astype(np.float64), np.asarray(recall, np.float64),
                       slack_px, self.true_px)

    def curves(self) -> dict[int, PRCurve]:
        """Slack -> PR curve, for every counted slack."""
        return {s: self.curve(s) for s in self.slacks_px}


def _reached(hist: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """From a histogram of codes 0..K, the count with code > j for each threshold j (K,)."""
    return np.cumsum(hist[::-1])[::-1][1:]


def precision_recall_curves(
    pred: npt.ArrayLike, truth: npt.ArrayLike, slacks_px: Iterable[int] = DEFAULT_SLACKS_PX,
    thresholds: npt.ArrayLike | None = None,
) -> dict[int, PRCurve]:
    """PR curves at several slacks, sharing the work that does not depend on the slack.

    Args:
        pred: (H, W) or (..., H, W) float scores (e.g. liquid confidence in [0, 1]).
        truth: same shape, nonzero = liquid.
        slacks_px: slack values in pixels (Chebyshev distance).
        thresholds: (K,) increasing; default 101 evenly spaced values in [0, 1].

    Returns:
        Slack -> :class:`PRCurve`, pooled over all frames.
    """
    counts = PRCounts(_check_thresholds(thresholds), tuple(slacks_px))
    counts.update(pred, truth)
    return counts.curves()


def precision_recall(
    pred: npt.ArrayLike, truth: npt.ArrayLike, slack_px: int = 0, thresholds: npt.ArrayLike | None = None,
) -> PRCurve:
    """Precision and recall with ``slack_px`` pixels of slack at every threshold.

    Args:
        pred: (H, W) or (..., H, W) float scores.
        truth: same shape, nonzero = liquid.
        slack_px: slack n >= 0 in pixels: (2n+1) x (2n+1) square neighbourhood.
        thresholds: (K,) increasing; default 101 evenly spaced values in [0, 1].

    Returns:
        The :class:`PRCurve`, pooled over all frames.

    Example:
        >>> truth = np.zeros((4, 4), np.uint8); truth[1, 1] = 1
        >>> pred = np.zeros((4, 4)); pred[1, 2] = 0.9
        >>> c = precision_recall(pred, truth, 1, [0.5])
        >>> float(c.precision[0]), float(c.recall[0])
        (1.0, 1.0)
    """
    return precision_recall_curves(pred, truth, (slack_px,), thresholds)[slack_px]


def _dilate_bruteforce(mask: np.ndarray, slack_px: int) -> np.ndarray:
    """Square dilation of (N,H,W) bool masks by shifting (rows, then columns); numpy only."""
    if slack_px == 0:
        return mask.copy()
    h, w = mask.shape[1:]
    s = slack_px
    rows = np.zeros_like(mask)
    padded = np.pad(mask, ((0, 0), (s, s), (0, 0)))
    for d in range(2 * s + 1):
        rows |= padded[:, d:d + h, :]
    out = np.zeros_like(mask)
    padded = np.pad(rows, ((0, 0), (0, 0), (s, s)))
    for d in range(2 * s + 1):
        out |= padded[:, :, d:d + w]
    return out


def precision_recall_bruteforce(
    pred: npt.ArrayLike, truth: npt.ArrayLike, slack_px: int, thresholds: Sequence[float] | npt.ArrayLike,
) -> PRCurve:
    """Reference implementation: one binary dilation pass per threshold (slow; for tests, benchmarks).

    Same arguments, conventions and result as :func:`precision_recall`.
    """
    t = _check_thresholds(thresholds)
    p, y = _as_frames(pred, truth)
    true = y.astype(bool)
    near_truth = _dilate_bruteforce(true, slack_px)
    true_px = int(true.sum())
    precision, recall = np.empty(t.size), np.empty(t.size)
    for j, threshold in enumerate(t):
        positive = p >= threshold
        n_pos = int(positive.sum())
        precision[j] = (positive & near_truth).sum() / n_pos if n_pos else 1.0
        found = (true & _dilate_bruteforce(positive, slack_px)).sum()
        recall[j] = found / true_px if true_px else np.nan
    return PRCurve(t, precision, recall, slack_px, true_px)
