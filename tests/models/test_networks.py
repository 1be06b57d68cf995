"""Reference networks: exact parameter counts, output size = input size, fusion, recurrence, loss."""

from __future__ import annotations

import math

import pytest
import torch

from uwlpd.errors import ShapeError, UnknownModelError
from uwlpd.models import InputBlock, build_from_spec, build_model, count_parameters, liquid_loss
from uwlpd.models.blocks import crop_to, feature_size

PAPER_COUNTS = {"fcn": 414_336, "mf-fcn": 477_824, "lstm-fcn": 437_508}


def test_parameter_counts_with_rgb() -> None:
    counts = {name: count_parameters(build_model(name, inputs="rgb")) for name in PAPER_COUNTS}
    block = count_parameters(InputBlock(3))
    print(f"\nparameters (RGB): input block {block:,}; " + "; ".join(f"{k} {v:,}" for k, v in counts.items()))
    assert block == 375_296
    assert counts == PAPER_COUNTS


def test_fusion_blocks_change_only_the_block() -> None:
    # Early fusion: only the first conv grows (25 weights per extra channel and filter);
    # late fusion: a second block, and head layers that see 64 channels.
    early = count_parameters(build_model("fcn", "gray+flow", "early"))
    assert early == PAPER_COUNTS["fcn"] + (4 - 3) * 25 * 32
    late = count_parameters(build_model("fcn", "gray+flow", "late"))
    block_1, block_3 = count_parameters(InputBlock(1)), count_parameters(InputBlock(3))
    assert late == PAPER_COUNTS["fcn"] - 375_296 + block_1 + block_3 + 32 * 64


@pytest.mark.parametrize(("height", "width"), [(300, 400), (160, 160)])
@pytest.mark.parametrize("name", ["fcn", "mf-fcn", "lstm-fcn"])
def test_output_size_equals_input_size(name: str, height: int, width: int) -> None:
    # MF-FCN with a 2-frame window: the output size does not depend on the window length.
    model = build_model(name, "rgb", frames=2) if name == "mf-fcn" else build_model(name, "rgb")
    x = torch.rand(1, 3, height, width) if name == "fcn" else torch.rand(1, 2, 3, height, width)
    with torch.no_grad():
        out = model(x)
    logits = out[0] if name == "lstm-fcn" else out
    expected = (1, 2, height, width) if name != "lstm-fcn" else (1, 2, 2, height, width)
    assert tuple(logits.shape) == expected


def test_transposed_conv_overshoots_by_12_and_is_cropped() -> None:
    assert feature_size(300) == 75 and feature_size(400) == 100 and feature_size(161) == 41
    model = build_model("fcn", "gray")
    with torch.no_grad():
        features = model.head(model.block(torch.rand(1, 1, 160, 160)))
        raw = model.upsample.deconv(features)
    assert tuple(raw.shape[-2:]) == (172, 172)
    assert crop_to(raw, 160, 160).shape[-2:] == (160, 160)
    assert crop_to(torch.zeros(1, 2, 10, 10), 12, 12).shape[-2:] == (12, 12)  # padded if short


def test_odd_sizes_and_late_fusion() -> None:
    model = build_model("fcn", "gray+flow", "late")
    with torch.no_grad():
        out = model((torch.rand(2, 1, 61, 83), torch.rand(2, 3, 61, 83)))
    assert tuple(out.shape) == (2, 2, 61, 83)
    with pytest.raises(ShapeError):
        model(torch.rand(1, 4, 64, 64))


def test_lstm_state_carries_over() -> None:
    torch.manual_seed(0)
    model = build_model("lstm-fcn", "gray").eval()
    x = torch.rand(1, 3, 1, 48, 48)
    with torch.no_grad():
        whole, _ = model(x)
        first, state = model(x[:, :2])
        second, _ = model(x[:, 2:], state)
    torch.testing.assert_close(torch.cat([first, second], dim=1), whole)


def test_mf_fcn_checks_window() -> None:
    model = build_model("mf-fcn", "gray", frames=4)
    with pytest.raises(ShapeError):
        model(torch.rand(1, 3, 1, 32, 32))


def test_registry_errors_and_spec() -> None:
    with pytest.raises(UnknownModelError, match="known: fcn, mf-fcn, lstm-fcn"):
        build_model("unet")
    with pytest.raises(UnknownModelError, match="late fusion needs two inputs"):
        build_model("fcn", "rgb", "late")
    with pytest.raises(UnknownModelError):
        build_model("fcn", "depth")
    model = build_model("mf-fcn", "gray+flow", "late", frames=3)
    rebuilt = build_from_spec(model.spec.model_dump())
    assert count_parameters(rebuilt) == count_parameters(model)


def test_loss_weights_not_liquid_by_a_tenth() -> None:
    # Zero logits: every pixel's cross-entropy is ln 2. One liquid pixel, three not-liquid:
    # (1 * ln2 + 3 * 0.1 * ln2) / 4 pixels.
    logits = torch.zeros(1, 2, 2, 2)
    target = torch.tensor([[[1, 0], [0, 0]]])
    assert liquid_loss(logits, target).item() == pytest.approx(math.log(2) * 1.3 / 4)
    sequence = liquid_loss(logits[:, None].repeat(1, 3, 1, 1, 1), target[:, None].repeat(1, 3, 1, 1))
    assert sequence.item() == pytest.approx(math.log(2) * 1.3 / 4)


def test_loss_leaves_out_pixels_outside_valid() -> None:
    # Logits (0, 0) give ln 2 per pixel; logits (0, 3) on a liquid pixel give ln(1 + e^-3).
    logits = torch.zeros(1, 2, 2, 2)
    logits[0, 1, 0, 1] = 3.0
    label = torch.tensor([[[1, 1], [0, 0]]])
    valid = torch.tensor([[[1, 1], [0, 1]]], dtype=torch.uint8)
    # Counted: (0,0) liquid ln2, (0,1) liquid ln(1+e^-3), (1,1) not liquid 0.1 ln2; over 3 pixels.
    by_hand = (math.log(2) + math.log(1 + math.exp(-3)) + 0.1 * math.log(2)) / 3
    assert liquid_loss(logits, label, valid=valid).item() == pytest.approx(by_hand, rel=1e-6)
    # What is outside valid contributes nothing: changing it changes neither the loss nor its gradient.
    other = logits.clone()
    other[0, :, 1, 0] = torch.tensor([5.0, -5.0])
    both = torch.stack([logits[0], other[0]]).requires_grad_(True)
    losses = [liquid_loss(both[i:i + 1], label, valid=valid) for i in range(2)]
    assert losses[0].item() == pytest.approx(losses[1].item(), rel=1e-7)
    grad = torch.autograd.grad(losses[0] + losses[1], both)[0]
    assert grad[:, :, 1, 0].abs().max().item() == 0.0 and grad[:, :, 0, 0].abs().max().item() > 0
    # Without valid (the paper): every pixel counts, over 4.
    everything = (math.log(2) + math.log(1 + math.exp(-3)) + 0.2 * math.log(2)) / 4
    assert liquid_loss(logits, label).item() == pytest.approx(everything, rel=1e-6)
    assert liquid_loss(logits, label, valid=torch.zeros_like(valid)).item() == 0.0
    with pytest.raises(ShapeError, match="valid must have the label's shape"):
        liquid_loss(logits, label, valid=valid[0])
