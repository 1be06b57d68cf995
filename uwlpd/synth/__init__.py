"""Synthetic raw captures with known truth: robot trials, calibration boards and simulated renders.

The generator renders simple shapes (a towel-covered table, a tilting source, an open target that
fills up, a falling stream of hot liquid, a person, a hand) with vectorised ray casting from two
cameras: the RGB-D color camera and a thermal camera a few centimetres away with its own field of
view and resolution. It writes recordings in the formats labs have (ROS 2 MCAP, ROS 1 bag, folder
of frames) with a ``trial.yaml`` sidecar, and its truth beside them in ``truth.npz``. Contact
sheets of a trial are pictures: :mod:`uwlpd.viz.synth`.
"""

from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording
from uwlpd.synth.camera import Camera, Rig, make_rig
from uwlpd.synth.robot import (
    ClockParams,
    RobotTrialParams,
    TrialRenderer,
    random_trial_params,
    write_robot_trial,
)
from uwlpd.synth.scene import Phenomena
from uwlpd.synth.sim import (
    SimRenderParams,
    parse_render_folder_name,
    random_sim_variables,
    render_folder_name,
    write_sim_render,
)
from uwlpd.synth.truth import TRUTH_FILE, Truth, load_truth, save_truth
from uwlpd.synth.writers import WRITERS, Topics

FORMATS = tuple(WRITERS)
"""Recording formats: ``mcap``, ``ros1``, ``folder``."""

__all__ = [
    "FORMATS",
    "TRUTH_FILE",
    "WRITERS",
    "BoardRecordingParams",
    "Camera",
    "ClockParams",
    "Phenomena",
    "Rig",
    "RobotTrialParams",
    "SimRenderParams",
    "Topics",
    "TrialRenderer",
    "Truth",
    "load_truth",
    "make_rig",
    "parse_render_folder_name",
    "random_sim_variables",
    "random_trial_params",
    "render_folder_name",
    "save_truth",
    "write_calibration_recording",
    "write_robot_trial",
    "write_sim_render",
]
