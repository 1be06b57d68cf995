"""The recipe's defaults are the paper's; bad combinations are refused."""

from __future__ import annotations

import pytest

from uwlpd.errors import ParamsError
from uwlpd.training import PAPER_BATCH, TrainParams


def test_defaults_are_the_papers_recipe() -> None:
    p = TrainParams()
    assert (p.lr, p.not_liquid_weight, p.crop_px, p.size) == (1e-4, 0.1, 160, (400, 300))
    assert (p.pretrain_steps, p.steps, p.window, p.unroll) == (61_000, 61_000, 32, 32)
    assert PAPER_BATCH == {"fcn": 32, "mf-fcn": 1, "lstm-fcn": 5}
    assert [TrainParams(model=m).batch for m in ("fcn", "mf-fcn", "lstm-fcn")] == [32, 1, 5]
    assert TrainParams(model="mf-fcn").model_options() == {"frames": 32}


def test_phases_split_the_step_counter() -> None:
    p = TrainParams(pretrain_steps=3, steps=2)
    assert p.phases() == [("pretrain", 0, 3), ("full", 3, 5)]
    assert [p.phase_of(s) for s in range(5)] == ["pretrain"] * 3 + ["full"] * 2
    assert TrainParams(pretrain_steps=0, steps=2).phases() == [("full", 0, 2)]


@pytest.mark.parametrize("fields", [
    {"inputs": "depth"}, {"inputs": "gray", "fusion": "late"}, {"size": (100, 80)},
    {"pretrain_steps": 0, "steps": 0}, {"lr": 0}, {"model": "unet"},
])
def test_bad_parameters_are_refused(fields: dict[str, object]) -> None:
    with pytest.raises(ParamsError, match="invalid training parameters"):
        TrainParams(**fields)  # type: ignore[arg-type]
