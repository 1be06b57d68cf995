"""LSTM-FCN: input block, a convolutional LSTM fed back with its own previous output, FCN head.

Configuration (the paper leaves it open; this one gives its 437,508 parameters with RGB input):

- input block: 32 channels (64 late-fused) at H/4 x W/4;
- feedback: the previous step's output image — its softmax confidences, (B, 2, H, W) — through
  three conv-pool layers, 7x7, 2 -> 1 -> 1 -> 1 channels, no bias, pool strides 2, 2, 1 (so it
  lands on the block's H/4 x W/4 grid): 98 + 49 + 49 = 196 parameters;
- LSTM: 64 hidden channels; the four gates (input, forget, cell, output) are 1x1 convolutions
  with bias over the concatenation [block features 32, feedback 1, previous hidden state 64]:
  4 x (97 x 64 + 64) = 25,088 parameters; no peephole connections;
  ``c' = f * c + i * g``, ``h' = o * tanh(c')``;
- head: 1x1 convolution 64 -> 64 with ReLU (4,160) and the transposed convolution (32,768).

Block 375,296 + 196 + 25,088 + 4,160 + 32,768 = 437,508. The initial hidden state, cell state
and previous output are zeros.
"""

from __future__ import annotations

from uwlpd.errors import require

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from uwlpd.models.blocks import Inputs, Upsample, conv_pool, head_1x1, image_size, make_input_block  # noqa: E402
from uwlpd.models.mf_fcn import fold_time  # noqa: E402

HIDDEN_CHANNELS = 64
FEEDBACK_KERNEL = 7
FEEDBACK_POOL_STRIDES = (2, 2, 1)

State = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""(hidden (B, 64, h, w), cell (B, 64, h, w), previous confidences (B, 2, H, W))."""


def lstm_update(gates: torch.Tensor, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One LSTM update from pre-activation gates.

    Args:
        gates: (B, 4K, h, w) pre-activations, in order input, forget, cell candidate, output.
        cell: (B, K, h, w) previous cell state.

    Returns:
        (hidden, cell), each (B, K, h, w).
    """
    i, f, g, o = gates.chunk(4, dim=1)
    cell = torch.sigmoid(f) * cell + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(cell), cell


class ConvLSTMCell(nn.Module):
    """LSTM whose gates are 1x1 convolutions (one conv computing all four gates).

    Shape:
        x (B, in_channels, h, w), state (B, K, h, w) twice -> (hidden, cell), each (B, K, h, w).
    """

    def __init__(self, in_channels: int, hidden_channels: int = HIDDEN_CHANNELS) -> None:
        super().__init__()
        self.hidden_channels = hidden_channels
        self.gates = nn.Conv2d(in_channels + hidden_channels, 4 * hidden_channels, 1)

    def forward(
        self, x: torch.Tensor, hidden: torch.Tensor, cell: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        return lstm_update(self.gates(torch.cat([x, hidden], dim=1)), cell)


class LSTMFCN(nn.Module):
    """Recurrent FCN (paper, Network Types: LSTM-FCN); see the module docstring.

    Args:
        in_channels: input channels per frame, or a pair for late fusion.

    Shape:
        (B, T, C, H, W) float32 (or a pair) and an optional state -> (B, T, 2, H, W) logits and
        the state after the last frame (pass it back in to continue a sequence).
    """

    def __init__(self, in_channels: int | tuple[int, int]) -> None:
        super().__init__()
        self.block = make_input_block(in_channels)
        self.feedback = nn.Sequential(*(
            conv_pool(2 if i == 0 else 1, 1, FEEDBACK_KERNEL, s, bias=False)
            for i, s in enumerate(FEEDBACK_POOL_STRIDES)
        ))
        self.lstm = ConvLSTMCell(self.block.out_channels + 1, HIDDEN_CHANNELS)
        self.head = head_1x1(HIDDEN_CHANNELS)
        self.upsample = Upsample(64)

    def initial_state(self, batch: int, size: tuple[int, int], features: torch.Tensor) -> State:
        """Zeros: hidden and cell on the feature grid, previous confidences at (H, W)."""
        h, w = features.shape[-2:]
        zeros = features.new_zeros((batch, HIDDEN_CHANNELS, h, w))
        return zeros, zeros.clone(), features.new_zeros((batch, 2, *size))

    def forward(self, x: Inputs, state: State | None = None) -> tuple[torch.Tensor, State]:
        folded, b, t = fold_time(x)
        size = image_size(folded)
        features = self.block(folded)  # the block does not depend on the recurrence: all frames at once
        features = features.reshape(b, t, *features.shape[1:])
        hidden, cell, previous = state if state is not None else self.initial_state(b, size, features)
        outputs = []
        for step in range(t):
            lstm_in = torch.cat([features[:, step], self.feedback(previous)], dim=1)
            hidden, cell = self.lstm(lstm_in, hidden, cell)
            logits = self.upsample(self.head(hidden), size)
            previous = torch.softmax(logits, dim=1)
            outputs.append(logits)
        return torch.stack(outputs, dim=1), (hidden, cell, previous)
