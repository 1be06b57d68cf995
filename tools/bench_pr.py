"""Benchmark: precision-recall with slack, histogram method vs per-threshold brute force.

450 frames at 400x300, slacks 0, 1, 2, 4, 8, 101 thresholds. The brute force (one binary
dilation per threshold and slack) is timed on a subset of the frames and scaled linearly to 450
(its cost is linear in frames); the two are checked to agree on that subset.

Run: ``.venv/bin/python tools/bench_pr.py [--frames 450] [--brute-frames 15]``
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from uwlpd.evaluation import (
    default_thresholds,
    pr_auc,
    precision_recall_bruteforce,
    precision_recall_curves,
)

SLACKS = (0, 1, 2, 4, 8)


def make_frames(frames: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A stream of liquid that wanders and a noisy detector: (T, 300, 400) float32 and uint8."""
    rng = np.random.default_rng(seed)
    truth = np.zeros((frames, 300, 400), np.uint8)
    for t in range(frames):
        x = 180 + int(40 * np.sin(t / 30))
        cv2.rectangle(truth[t], (x, 80), (x + 6 + t % 5, 220), 1, -1)
        cv2.circle(truth[t], (x, 240), 25, 1, -1)
    blurred = np.stack([cv2.GaussianBlur(f.astype(np.float32), (0, 0), 3) for f in truth])
    pred = np.clip(0.5 * blurred + 0.6 * rng.random(truth.shape, dtype=np.float32), 0, 1).astype(np.float32)
    return pred, truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=450)
    parser.add_argument("--brute-frames", type=int, default=15)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    pred, truth = make_frames(args.frames)
    thresholds = default_thresholds()

    runs = []
    for _ in range(3):
        start = time.perf_counter()
        curves = precision_recall_curves(pred, truth, SLACKS, thresholds)
        runs.append(time.perf_counter() - start)
    fast_s = min(runs)

    n = args.brute_frames
    start = time.perf_counter()
    brute = {s: precision_recall_bruteforce(pred[:n], truth[:n], s, thresholds) for s in SLACKS}
    brute_subset_s = time.perf_counter() - start
    brute_s = brute_subset_s * args.frames / n
    subset = precision_recall_curves(pred[:n], truth[:n], SLACKS, thresholds)
    agree = all(np.array_equal(subset[s].precision, brute[s].precision)
                and np.array_equal(subset[s].recall, brute[s].recall) for s in SLACKS)

    print(f"frames {args.frames} x 300x400, slacks {SLACKS}, {thresholds.size} thresholds, 1 OpenCV thread")
    print(f"histogram method: {fast_s:.3f} s (best of 3; runs {', '.join(f'{r:.3f}' for r in runs)})"
          f"  -> {args.frames / fast_s:,.0f} frames/s for all 5 slacks")
    print(f"brute force: {brute_subset_s:.2f} s on {n} frames, scaled to {args.frames}: {brute_s:.1f} s")
    print(f"speed-up: {brute_s / fast_s:,.0f}x   results equal on the subset: {agree}")
    print("AUC per slack: " + ", ".join(f"{s}: {pr_auc(c):.3f}" for s, c in curves.items()))
    print(f"within 2 s: {fast_s <= 2.0}   >= 10x: {brute_s / fast_s >= 10}")


if __name__ == "__main__":
    main()
