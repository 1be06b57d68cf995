"""Area under a precision–recall curve."""

from __future__ import annotations

import numpy as np

from uwlpd.evaluation.pr import PRCurve


def pr_auc(curve: PRCurve) -> float:
    """Area under the PR curve, by the trapezoid rule over recall.

    The points are taken from the highest threshold to the lowest, along which recall never
    decreases (several thresholds with the same recall are a vertical run and add no area). From
    the highest threshold's point the precision is held constant down to recall 0, so a curve that
    never reaches recall 0 (a detector whose top scores already cover some liquid) is not cut
    short. The area lies in [0, 1] and is 1 only where some threshold gives precision and recall 1.

    Args:
        curve: a :class:`PRCurve`.

    Returns:
        The area, or NaN when the curve has no recall (no true liquid was counted).

    Example:
        >>> import numpy as np
        >>> c = PRCurve(np.array([0.0, 0.5]), np.array([0.5, 1.0]), np.array([1.0, 0.5]), 0, 2)
        >>> pr_auc(c)  # 0.5 * 1.0 (held) + 0.5 * (1.0 + 0.5) / 2
        0.875
    """
    recall, precision = np.asarray(curve.recall), np.asarray(curve.precision)
    if recall.size == 0 or np.isnan(recall).any():
        return float("nan")
    r = np.concatenate([[0.0], recall[::-1]])
    p = np.concatenate([[precision[-1]], precision[::-1]])
    return float(np.sum(np.diff(r) * (p[1:] + p[:-1]) / 2.0))
