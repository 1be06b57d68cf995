"""Every ``*Params`` model raises one ParamsError naming each bad field; the CLI names the flags."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from uwlpd.calib.calibrate import CalibrationParams
from uwlpd.cli.main import cli
from uwlpd.errors import ParamsError, UwlpdError
from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.ingest.sim import SimIngestParams
from uwlpd.meta.base import ParamsModel
from uwlpd.models.baseline import BaselineParams
from uwlpd.synth.calibration import BoardRecordingParams
from uwlpd.synth.robot import ClockParams, RobotTrialParams
from uwlpd.synth.sim import SimRenderParams

PARAMS: list[type[ParamsModel]] = [CalibrationParams, GroundTruthParams, SimIngestParams, BaselineParams,
                                   BoardRecordingParams, ClockParams, RobotTrialParams, SimRenderParams]


@pytest.mark.parametrize("model", PARAMS, ids=lambda m: m.__name__)
def test_an_unknown_field_is_a_params_error_naming_it(model: type[ParamsModel]) -> None:
    with pytest.raises(ParamsError) as caught:
        model.model_validate({"no_such_knob": 1})
    assert isinstance(caught.value, UwlpdError) and isinstance(caught.value, ValueError)
    assert ("no_such_knob", "unknown field (not part of the schema)") in caught.value.problems
    assert str(caught.value).startswith(f"invalid {model.what}:")


def test_the_loader_and_training_params_are_params_models_too() -> None:
    pytest.importorskip("torch")
    from uwlpd.loaders.datasets import LoaderParams
    from uwlpd.training.config import TrainParams
    from uwlpd.training.runner import EvalParams

    for model in (LoaderParams, TrainParams, EvalParams):
        assert issubclass(model, ParamsModel)
        with pytest.raises(ParamsError):
            model(no_such_knob=1)  # type: ignore[call-arg]


def test_a_check_across_fields_reads_as_its_own_sentence() -> None:
    pytest.importorskip("torch")
    from uwlpd.training.config import TrainParams

    with pytest.raises(ParamsError) as caught:
        TrainParams(inputs="gray", fusion="late")
    assert caught.value.problems == (("", "late fusion needs two inputs (rgb+flow, gray+flow), not 'gray'"),)
    assert "(root)" not in str(caught.value) and "Value error" not in str(caught.value)


def _stderr(*args: str) -> str:
    result = CliRunner().invoke(cli, list(args))
    assert result.exit_code == 1 and "Traceback" not in result.stderr, result.stderr
    return result.stderr


def test_cli_messages_name_the_flags(tmp_path: object) -> None:
    pytest.importorskip("torch")
    err = _stderr("train", str(tmp_path), "-o", f"{tmp_path}/run", "--crop", "0", "--lr", "0")
    assert "--lr: Input should be greater than 0" in err and "--crop: Input should be greater" in err
    assert "crop_px" not in err
    err = _stderr("synth", "calibration", f"{tmp_path}/cal", "--board", "1x6")
    assert "--board (cols): Input should be greater than or equal to 2" in err
    err = _stderr("train", str(tmp_path), "-o", f"{tmp_path}/run2", "--inputs", "gray", "--fusion", "late")
    assert err == ("error: invalid training parameters:\n"
                   "  late fusion needs two inputs (rgb+flow, gray+flow), not 'gray'\n")
