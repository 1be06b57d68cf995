"""The sample order depends only on the step number, so a resumed run draws the same batches."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from uwlpd.training.batches import StepBatches, batch_keys

from .conftest import fast_params


def test_an_epoch_visits_each_sample_once() -> None:
    keys = [k for s in range(3) for k in batch_keys(7, 2, 0, "full", s)]
    assert {e for e, _ in keys} == {0} and len({i for _, i in keys}) == 6
    assert batch_keys(7, 2, 0, "full", 3)[0][0] == 1  # 3 batches an epoch, then the next epoch


def test_epochs_and_phases_reshuffle_and_small_sets_fill_a_batch() -> None:
    assert batch_keys(50, 5, 0, "full", 0) != batch_keys(50, 5, 0, "full", 10)
    assert batch_keys(50, 5, 0, "full", 0) != batch_keys(50, 5, 0, "pretrain", 0)
    keys = batch_keys(3, 5, 0, "full", 0)
    assert len(keys) == 5 and {i for _, i in keys} == {0, 1, 2}


def test_resumed_batches_continue_the_uninterrupted_order() -> None:
    whole = list(StepBatches(9, 2, 4, "pretrain", 0, 10))
    assert list(StepBatches(9, 2, 4, "pretrain", 6, 4)) == whole[6:]
    assert len(StepBatches(9, 2, 4, "pretrain", 6, 4)) == 4


def test_ignore_invalid_brings_valid_into_the_batches_and_the_loss(dataset: Path) -> None:
    """Robot frames have valid = 0 in their first two columns: with the option those pixels drop out."""
    from uwlpd.models import build_model, liquid_loss
    from uwlpd.training.batches import logits_and_label, phase_dataset

    losses = {}
    for ignore in (False, True):
        params = fast_params(ignore_invalid=ignore, pretrain_steps=0)
        data = phase_dataset(params, str(dataset), ["r0", "r1"], "full")
        batch = torch.utils.data.default_collate([data[i] for i in range(4)])
        assert ("valid" in batch) is ignore
        torch.manual_seed(0)
        model = build_model("fcn", "gray+flow").eval()
        with torch.no_grad():
            logits, label, valid = logits_and_label(model, params, batch)
            losses[ignore] = liquid_loss(logits, label, params.not_liquid_weight, valid).item()
        if ignore:
            assert valid is not None and (valid[..., :2] == 0).all() and (valid[..., 2:] == 1).all()
            by_hand = liquid_loss(logits[..., 2:], label[..., 2:], params.not_liquid_weight)  # the valid columns
            assert losses[True] == pytest.approx(by_hand.item(), rel=1e-6)
    assert losses[True] != pytest.approx(losses[False], rel=1e-4)
