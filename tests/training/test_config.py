"""The recipe's defaults are the paper's; bad combinations are refused."""

from __future__ import annotations

import pytest

from uwlpd.errors import ParamsError
from uwlpd.loaders.params import LoaderParams
from uwlpd.training import PAPER_BATCH, TrainParams


def test_defaults_are_the_papers_recipe() -> None:
    p = TrainParams()
    assert (p.lr, p.not_liquid_weight, p.loader.crop_px, p.loader.size) == (1e-4, 0.1, 160, (400, 300))
    assert (p.loader.inputs, p.loader.label, p.loader.ignore_invalid) == ("gray+flow", "liquid", False)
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


def test_the_loader_is_nested_and_flat_options_go_into_it() -> None:
    p = TrainParams(inputs="rgb", target="liquid_all", size=(64, 48), crop_px=32, seed=4, ignore_invalid=True)
    assert p.loader == LoaderParams(inputs="rgb", label="liquid_all", size=(64, 48), crop_px=32, seed=4,
                                    ignore_invalid=True)
    assert "inputs" not in p.model_dump() and p.model_dump()["loader"]["label"] == "liquid_all"
    # Loader fields not given keep the recipe's defaults, whichever way the loader is given.
    nested = TrainParams(loader=LoaderParams(inputs="rgb"), seed=2)
    assert (nested.loader.crop_px, nested.loader.seed) == (160, 2)
    assert TrainParams(seed=2, loader={"seed": 9}).loader.seed == 9
    assert TrainParams.model_validate(p.model_dump()) == p
    assert p.phase_loader("pretrain").crop_px == 32 and p.phase_loader("full").crop_px is None
    flat = p.flat()
    assert (flat["inputs"], flat["target"], flat["size"], flat["crop_px"]) == ("rgb", "liquid_all", (64, 48), 32)
    assert "loader" not in flat and "label" not in flat


def test_pretraining_needs_a_crop() -> None:
    with pytest.raises(ParamsError, match="pre-training needs crops"):
        TrainParams(loader={"crop_px": None})
    assert TrainParams(loader={"crop_px": None}, pretrain_steps=0).loader.crop_px is None


def test_the_loader_refuses_its_old_label_name() -> None:
    with pytest.raises(ParamsError, match="'target' is now called 'label'"):
        LoaderParams(target="liquid")  # type: ignore[call-arg]
    with pytest.raises(ParamsError, match=r"loader\.inputs: unknown inputs"):
        TrainParams(loader={"inputs": "depth"})
