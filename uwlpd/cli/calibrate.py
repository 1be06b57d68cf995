"""``uwlpd calibrate``: the thermal-to-color map from board views."""

from __future__ import annotations

import os
import warnings

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS


@click.command("calibrate")
@click.argument("source", type=click.Path(exists=True))
@click.option("-o", "--output", default="calib.json", show_default=True, type=click.Path(dir_okay=False),
              help="CalibrationMeta JSON to write (corners go to <stem>.points.npz beside it); folders are created.")
@click.option("--board", default="9x6", show_default=True, help="Inner corners, COLSxROWS.")
@click.option("--max-rmse", type=click.FloatRange(0, min_open=True), default=2.0, show_default=True,
              help="Refuse a fit worse than this, thermal px.")
@click.option("--min-frames", type=click.IntRange(min=1), default=3, show_default=True,
              help="Fewest views with the board.")
@click.option("--every", type=click.IntRange(min=1), default=1, show_default=True,
              help="Use every n-th frame of a recording.")
@click.option("--mapping", type=click.Choice(["affine", "homography"]), default="affine", show_default=True,
              help="Mapping model ingest registers with; the report gives the residuals of both.")
@click.option("--estimate-lens", type=click.Choice(["thermal", "color", "both"]), default=None,
              help="Estimate the intrinsics and distortion of these cameras from the board views.")
@click.option("--thermal-camera", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Thermal intrinsics + distortion: an OpenCV or ROS camera YAML.")
@click.option("--color-camera", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Color intrinsics + distortion: an OpenCV or ROS camera YAML.")
@click.option("--ignore-camera-info", is_flag=True, help="Do not take lenses from the recording's CameraInfo.")
@click.option("--no-parallax", is_flag=True, help="Fit the map alone, even where the views have depth.")
@click.option("--color-topic", default=None, help="Color image topic (default: found by message type and encoding).")
@click.option("--thermal-topic", default=None, help="Thermal image topic.")
@click.option("--depth-topic", default=None, help="Depth image topic (optional: without depth, no parallax).")
@click.option("--overlay", type=click.Path(dir_okay=False), default=None,
              help="Overlay PNG (thermal edges over color); default <stem>.overlay.png.")
@click.option("--sheet", type=click.Path(dir_okay=False), default=None,
              help="Detection sheet PNG (every view, corners, misses, residuals); default <stem>.detections.png.")
@click.option("--max-image-pixels", type=click.IntRange(min=1), default=DEFAULT_MAX_IMAGE_PIXELS, show_default=True,
              help="Decoded-size limit of a recording's compressed images, px (refused before decoding).")
@handle_errors
def calibrate(source: str, output: str, board: str, max_rmse: float, min_frames: int, every: int, mapping: str,
              estimate_lens: str | None, thermal_camera: str | None, color_camera: str | None,
              ignore_camera_info: bool, no_parallax: bool,
              color_topic: str | None, thermal_topic: str | None, depth_topic: str | None, overlay: str | None,
              sheet: str | None, max_image_pixels: int) -> None:
    """Fit the thermal-to-color map from a board recording or a folder of image pairs."""
    from uwlpd.calib.calibrate import CalibrationParams, calibrate_path, save_calibration
    from uwlpd.calib.lens import read_camera_yaml
    from uwlpd.errors import CalibrationError, CalibrationWarning, UwlpdError
    from uwlpd.meta.calibration import BoardSpec
    from uwlpd.viz.calibration import write_pictures, write_sheet

    try:
        cols, rows = (int(v) for v in board.lower().split("x"))
        spec = BoardSpec(cols=cols, rows=rows)
    except ValueError:
        raise UserError(f"--board {board!r}: expected COLSxROWS inner corners, e.g. 9x6") from None
    estimate = {"thermal": ("thermal",), "color": ("color",), "both": ("color", "thermal")}.get(estimate_lens or "", ())
    params = CalibrationParams(board=spec, max_rmse_px=max_rmse, min_frames=min_frames, every=every,
                               mapping=mapping, estimate_lenses=estimate, camera_info=not ignore_camera_info,
                               parallax=not no_parallax, max_image_pixels=max_image_pixels)
    lenses = {camera: read_camera_yaml(path) for camera, path in (("thermal", thermal_camera), ("color", color_camera))
              if path is not None}
    topics = {"color": color_topic, "thermal": thermal_topic, "depth": depth_topic}
    stem = os.path.splitext(output)[0]
    image, detections = overlay or f"{stem}.overlay.png", sheet or f"{stem}.detections.png"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CalibrationWarning)  # the report below says them
            with ProgressBars() as bars:
                result = calibrate_path(source, params, topics=topics, lenses=lenses, progress=bars)
    except CalibrationError as exc:
        report = exc.report
        if report is None or not report.views:
            raise
        try:
            os.makedirs(os.path.dirname(os.path.abspath(detections)), exist_ok=True)
            write_sheet(source, report, detections, every=every, topics=topics)
        except (OSError, UwlpdError):
            raise UserError(f"{exc}\nno calibration written") from exc
        raise UserError(f"{exc}\nno calibration written; the views are drawn in {detections}") from exc
    written = save_calibration(result, output)
    write_pictures(source, result, image, detections, every=every, topics=topics)
    _report(result)
    click.echo("wrote " + ", ".join([*written, image, detections]))


def _report(result: object) -> None:
    from uwlpd.meta.calibration import Calibration

    assert isinstance(result, Calibration) and result.report is not None
    meta, report = result.meta, result.report
    n = len(report.views)
    click.echo(f"board found in color in {len(report.found_color)} of {n} views, in thermal in "
               f"{len(report.found_thermal)}, in both in {len(report.found_both)}; used {len(meta.frames_used)} "
               f"(rejected {len(meta.frames_rejected)})")
    for model, fit in meta.models.items():
        mark = "*" if model == meta.mapping else " "
        click.echo(f" {mark}{model:<10} RMSE {fit.rmse_thermal_px:.3f} thermal px ({fit.rmse_px:.3f} color px)")
    chosen = meta.models.get(meta.mapping)
    if chosen is not None:
        for view, value in chosen.frame_rmse_thermal_px.items():
            color = chosen.frame_rmse_px.get(view, float("nan"))
            click.echo(f"    {view}: {value:.3f} thermal px, {color:.3f} color px"
                       + ("  (rejected)" if view in meta.frames_rejected else ""))
    for camera, lens in (("thermal", meta.thermal_lens), ("color", meta.color_lens)):
        if lens is not None:
            k = ", ".join(f"{d:.4f}" for d in lens.distortion[:2])
            click.echo(f"{camera} lens ({lens.source}): f {lens.fx:.1f} px, k1, k2 {k}")
    if meta.parallax_px_m is not None and meta.reference_depth_m is not None:
        sx, sy = meta.parallax_px_m
        click.echo(f"parallax ({sx:.2f}, {sy:.2f}) px m, map exact at {meta.reference_depth_m:.3f} m: "
                   "ingest registers each pixel at its own depth")
    else:
        click.echo("no parallax: the boards lack depth or stand at one depth; the map holds at that depth only")
    for message in report.warnings:
        click.echo(f"warning: {message}", err=True)


def register(group: click.Group) -> None:
    """Add the command to the CLI."""
    group.add_command(calibrate)
