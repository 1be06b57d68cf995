"""FCN: input block, two 1x1 convolutions (ReLU after each), transposed convolution."""

from __future__ import annotations

from uwlpd.errors import require

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from uwlpd.models.blocks import Inputs, Upsample, head_1x1, image_size, make_input_block  # noqa: E402


class FCN(nn.Module):
    """Single-frame fully convolutional network (paper, Network Types: FCN).

    With RGB input: 375,296 (block) + 2,112 + 4,160 (1x1 convs) + 32,768 (transposed conv)
    = 414,336 parameters.

    Args:
        in_channels: input channels, or a pair for late fusion.

    Shape:
        (B, C, H, W) float32, or a pair for late fusion -> (B, 2, H, W) logits
        (channel 0 not-liquid, 1 liquid; softmax gives confidences in [0, 1]).
    """

    def __init__(self, in_channels: int | tuple[int, int]) -> None:
        super().__init__()
        self.block = make_input_block(in_channels)
        self.head = nn.Sequential(head_1x1(self.block.out_channels), head_1x1(64))
        self.upsample = Upsample(64)

    def forward(self, x: Inputs) -> torch.Tensor:
        out: torch.Tensor = self.upsample(self.head(self.block(x)), image_size(x))
        return out
