"""Random trial sets draw their targets from the training set, the held-out set, or both."""

from __future__ import annotations

import pytest

from uwlpd.errors import SynthError
from uwlpd.meta.vocab import ROBOT_VOCABULARY, UNSEEN_TEST_TARGETS
from uwlpd.synth.robot import TRAINING_TARGETS, random_trial_params


def _targets(targets: str, n: int = 60) -> set[str]:
    return {random_trial_params(i, 3, targets).variables.target for i in range(n)}


def test_each_target_set_draws_only_and_all_of_its_targets() -> None:
    assert _targets("training") == set(TRAINING_TARGETS)
    assert _targets("unseen") == set(UNSEEN_TEST_TARGETS)
    assert _targets("all", 200) == set(map(str, ROBOT_VOCABULARY["target"]))
    assert not set(TRAINING_TARGETS) & set(UNSEEN_TEST_TARGETS)


def test_the_default_set_is_the_training_targets_with_the_same_draws() -> None:
    for i in range(10):
        assert random_trial_params(i, 5) == random_trial_params(i, 5, "training")


def test_an_unknown_target_set_is_an_error_naming_the_choices() -> None:
    with pytest.raises(SynthError, match="training, unseen, all"):
        random_trial_params(0, 0, "novel")
