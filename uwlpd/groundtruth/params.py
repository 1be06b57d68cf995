"""Parameters of the ground-truth pipeline, each with its documented default."""

from __future__ import annotations

from typing import ClassVar

from pydantic import ConfigDict, Field

from uwlpd.meta.base import ParamsModel


class GroundTruthParams(ParamsModel):
    """Every knob of the thermal ground truth (DESIGN.md, "Ground truth").

    All values go into each trial's provenance (``provenance.groundtruth``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "ground-truth parameters"

    threshold: float = Field(0.6, gt=0, lt=1, description="Normalized temperature above which a pixel is liquid.")
    onset_c: float = Field(
        50.0,
        description="Liquid onset: first frame whose hottest valid pixel exceeds this, deg C. Heated water "
        "leaves the lip at >= 55 C; skin (<= 37 C), a lid warmed by the previous trial and water that "
        "soaked into the towel and cooled (<= 48 C) stay below it.",
    )
    onset_fraction: float = Field(
        0.8, gt=0, lt=1,
        description="Relative radiometry (no temperature) only: onset is the first frame whose hottest valid "
        "pixel lies this far from the background (median frame minimum) to the trial's hottest pixel. In the "
        "synthetic scenes 50 C sits at 0.82 and a warm lid at 0.74 of that span; with water leaving the lip "
        "at 60-70 C in a 22 C room, a 48 C lid sits at 0.6-0.7.",
    )
    onset_rise: float = Field(
        0.1, ge=0, lt=1,
        description="Relative radiometry only: a trial has an onset only where its hottest pixel exceeds the "
        "first frame's by this fraction of that span (something hotter entered the scene); an empty source "
        "stays below (0.01 in the synthetic scenes, 0.25 for hot water over a warm lid).",
    )
    use_parallax: bool = Field(
        True, description="Register candidate liquid pixels at their own depth where the calibration measured "
        "the parallax of the cameras' baseline."
    )
    use_onset: bool = Field(True, description="Frames before onset reuse the onset frame's min/max.")
    use_table: bool = Field(True, description="Drop liquid on the table plane (a spill soaked into the towel).")
    use_depth_filter: bool = Field(True, description="Drop liquid nearer than near_m where a trial asks for it.")
    track_target: bool = Field(True, description="Find the target again every few frames where it can move.")
    near_m: float | None = Field(None, gt=0, description="Depth filter distance, m; a trial's own near_m wins.")
    plane_voxel_m: float = Field(0.01, gt=0, description="Voxel size of the cloud the plane is fitted to, m.")
    plane_distance_m: float = Field(0.008, gt=0, description="RANSAC inlier distance of the plane fit, m.")
    plane_iterations: int = Field(500, ge=10, description="RANSAC iterations of the plane fit.")
    plane_frames: int = Field(5, ge=1, description="Frames (spread over the trial) whose median depth is fitted.")
    min_plane_inliers: float = Field(0.25, gt=0, le=1, description="Fewest inliers of a plausible table, fraction.")
    table_tolerance_m: float = Field(0.012, gt=0, description="A pixel within this of the plane is table, m.")
    container_min_height_m: float = Field(0.015, gt=0, description="Points this far above the plane are objects, m.")
    container_contact_m: float = Field(0.03, gt=0, description="The target's lowest point is this near the plane, m.")
    cluster_eps_m: float = Field(0.02, gt=0, description="DBSCAN neighbourhood of the object clusters, m.")
    cluster_min_points: int = Field(8, ge=1, description="DBSCAN core size.")
    lip_margin_px: int = Field(12, ge=0, description="Widening of the column band above the target's lip, px.")
    container_max_height_m: float = Field(
        0.4, gt=0, description="Points higher than this above the plane are not the target, m."
    )
    cluster_stride_px: int = Field(
        2, ge=1, description="Pixel stride of the clouds the plane is fitted to and the target is clustered in."
    )
    cluster_voxel_m: float = Field(0.01, gt=0, description="Voxel size of the cloud the target is clustered in, m.")
    target_every_frames: int = Field(5, ge=1, description="With a moving target, find it again every n frames.")
