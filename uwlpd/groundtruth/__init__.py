"""Thermal ground truth: normalize, threshold, table removal (Open3D), depth filter, pipeline."""

from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.groundtruth.pipeline import GroundTruthInputs, GroundTruthResult, ground_truth

__all__ = ["GroundTruthInputs", "GroundTruthParams", "GroundTruthResult", "ground_truth"]
