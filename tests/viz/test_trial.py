"""``uwlpd show``: one frame as a panel; an index outside -T..T-1 is an error naming the trial's length."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import FrameIndexError
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.examples import sim_arrays, sim_meta
from uwlpd.viz.trial import frame_index, trial_panel

from ..conftest import make_robot

LONG_SIM_ID = "scene10_render_v3_N_NW_low_far_5_6_02_133_True"


@pytest.fixture
def ds(tmp_path: Path, info: DatasetInfo) -> Path:
    path = tmp_path / "v.zarr"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_robot("r0", frames=57))
        w.add_trial(sim_meta(LONG_SIM_ID, np.random.default_rng(0)), sim_arrays(3, 120, 160))
    return path


@pytest.mark.parametrize("frame", ["9999", "57", "-58"])
def test_frame_out_of_range_is_an_error(ds: Path, tmp_path: Path, frame: str) -> None:
    png = tmp_path / "x.png"
    result = CliRunner().invoke(cli, ["show", str(ds), "r0", "--frame", frame, "-o", str(png)])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "error: trial 'r0' has 57 frames" in result.stderr and f"frame {frame} does not exist" in result.stderr
    assert not png.exists()


@pytest.mark.parametrize(("frame", "index"), [("-1", 56), ("-57", 0), ("56", 56), ("0", 0)])
def test_frames_in_range_count_from_the_end_when_negative(
    ds: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, frame: str, index: int
) -> None:
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(cli, ["show", str(ds), "r0", "--frame", frame])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"wrote r0-{index:04d}.png" and (tmp_path / f"r0-{index:04d}.png").is_file()


def test_frame_index_error_is_typed(ds: Path) -> None:
    with uwlpd.open_dataset(ds) as d:
        trial = d.trials["r0"]
        assert frame_index(trial, -1) == 56
        with pytest.raises(IndexError, match="57 frames"):
            frame_index(trial, 57)
        with pytest.raises(FrameIndexError):
            trial_panel(d, trial, -58)


def test_long_sim_id_title_fits_the_panel(ds: Path) -> None:
    """The sim panel is 160 px wide; its caption is drawn inside it (not cut at the edge)."""
    with uwlpd.open_dataset(ds) as d:
        trial = d.trials[LONG_SIM_ID]
        panel = trial_panel(d, trial, 0)
        plain = trial.color[0]
    assert panel.shape == (120, 160, 3)  # sim trials have no depth or thermal: one panel
    white = (panel == 255).all(axis=-1) & ~(plain == 255).all(axis=-1)
    columns = np.nonzero(white.any(axis=0))[0]
    assert columns.size and columns.max() < 160 - 4
    rows = np.nonzero(white.any(axis=1))[0]
    assert rows.max() > 30  # wrapped onto more than one line at this width
    assert cv2.imencode(".png", panel)[0]
