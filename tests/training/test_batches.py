"""The sample order depends only on the step number, so a resumed run draws the same batches."""

from __future__ import annotations

from uwlpd.training.batches import StepBatches, batch_keys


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
