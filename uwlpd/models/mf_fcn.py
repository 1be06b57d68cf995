"""MF-FCN: one input block shared over a window of frames, features concatenated, FCN head."""

from __future__ import annotations

from uwlpd.errors import ShapeError, require

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from uwlpd.models.blocks import Inputs, Upsample, head_1x1, image_size, make_input_block  # noqa: E402


def fold_time(x: Inputs) -> tuple[Inputs, int, int]:
    """(B, T, C, H, W) (or a pair of them) to (B*T, C, H, W); also returns B and T."""
    tensors = [x] if isinstance(x, torch.Tensor) else list(x)
    shapes = {(t.shape[0], t.shape[1]) for t in tensors}
    if any(t.ndim != 5 for t in tensors) or len(shapes) != 1:
        raise ShapeError(f"expected (B, T, C, H, W) input(s), got {[tuple(t.shape) for t in tensors]}")
    b, t = shapes.pop()
    folded = [v.reshape(b * t, *v.shape[2:]) for v in tensors]
    return (folded[0] if isinstance(x, torch.Tensor) else tuple(folded)), int(b), int(t)


class MFFCN(nn.Module):
    """Multi-frame FCN (paper, Network Types: MF-FCN).

    The input block (shared weights) runs on each of ``frames`` frames; the features are
    concatenated channel-wise in frame order (``frames`` x 32 = 1024 channels for a standard
    block) and go through two 1x1 convolutions and the transposed convolution. The output is the
    label image of the window's **last** frame, so the network can run causally along a trial;
    for the first frames of a trial, repeat frame 0 to fill the window. With RGB input and 32
    frames: 375,296 + 65,600 + 4,160 + 32,768 = 477,824 parameters.

    Args:
        in_channels: input channels per frame, or a pair for late fusion.
        frames: window length T (the paper: 32).

    Shape:
        (B, T, C, H, W) float32 (or a pair) -> (B, 2, H, W) logits for frame T-1.
    """

    def __init__(self, in_channels: int | tuple[int, int], frames: int = 32) -> None:
        super().__init__()
        self.frames = frames
        self.block = make_input_block(in_channels)
        self.head = nn.Sequential(head_1x1(frames * self.block.out_channels), head_1x1(64))
        self.upsample = Upsample(64)

    def forward(self, x: Inputs) -> torch.Tensor:
        folded, b, t = fold_time(x)
        if t != self.frames:
            raise ShapeError(f"this MF-FCN takes windows of {self.frames} frames, got {t}")
        features = self.block(folded)
        features = features.reshape(b, t * features.shape[1], *features.shape[2:])
        out: torch.Tensor = self.upsample(self.head(features), image_size(folded))
        return out
