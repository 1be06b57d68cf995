"""Input blocks (standard, early and late fusion) and the shared output layer.

Input block (paper, Input Blocks): five conv-pool layers, each a convolution ("same" padding),
ReLU and max pooling; kernels 5, 5, 5, 5, 17, 32 filters each. The first two pools have
stride 2, the others stride 1. The pooling window is not given by the paper: here it is 3x3 with
padding 1, so a stride-2 pool maps H to ceil(H/2) and a stride-1 pool keeps the size. The block
maps (B, C, H, W) to (B, 32, ceil(ceil(H/2)/2), ceil(ceil(W/2)/2)): 32 x 75 x 100 for 300 x 400.
With 3 input channels it has 375,296 parameters.

Early fusion is a standard block over the concatenated channels; late fusion runs one standard
block per input and concatenates their outputs to 64 channels.

Output layer: a transposed convolution, 2 filters of 16x16, stride 4, no bias, which maps h to
4h + 12; the result is cropped to the input size starting 6 pixels in ((16 - 4) / 2, so a
multiple-of-4 input is cut evenly on both sides: 312 x 412 -> 300 x 400, 172 x 172 -> 160 x 160),
and zero-padded at the bottom/right in the (unreached) case it were smaller.
"""

from __future__ import annotations

from collections.abc import Sequence

from uwlpd.errors import ShapeError, require

require("torch", "models")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from torch import nn  # noqa: E402

BLOCK_KERNELS = (5, 5, 5, 5, 17)
BLOCK_POOL_STRIDES = (2, 2, 1, 1, 1)
BLOCK_CHANNELS = 32
UPSAMPLE_KERNEL, UPSAMPLE_STRIDE = 16, 4
CROP_OFFSET = (UPSAMPLE_KERNEL - UPSAMPLE_STRIDE) // 2

Inputs = torch.Tensor | Sequence[torch.Tensor]
"""A network input: one tensor, or a pair of tensors for late fusion."""


def conv_pool(
    in_channels: int, out_channels: int, kernel: int, pool_stride: int, bias: bool = True,
) -> nn.Sequential:
    """Convolution ("same" padding), ReLU, 3x3 max pool with the given stride (padding 1)."""
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, padding=kernel // 2, bias=bias),
        nn.ReLU(inplace=True),
        nn.MaxPool2d(3, stride=pool_stride, padding=1),
    )


def feature_size(size: int) -> int:
    """Height or width after an input block: ``ceil(ceil(size / 2) / 2)``."""
    half = (size + 1) // 2
    return (half + 1) // 2


class InputBlock(nn.Module):
    """Standard (or, over concatenated channels, early-fusion) input block.

    Args:
        in_channels: channels of the input (3 RGB, 1 gray, 3 flow, 4 or 6 early-fused).

    Shape:
        (B, in_channels, H, W) float32 -> (B, 32, feature_size(H), feature_size(W)).
    """

    def __init__(self, in_channels: int) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = BLOCK_CHANNELS
        channels = [in_channels] + [BLOCK_CHANNELS] * len(BLOCK_KERNELS)
        self.layers = nn.Sequential(*(
            conv_pool(channels[i], channels[i + 1], k, s)
            for i, (k, s) in enumerate(zip(BLOCK_KERNELS, BLOCK_POOL_STRIDES, strict=True))
        ))

    def forward(self, x: Inputs) -> torch.Tensor:
        if not isinstance(x, torch.Tensor):
            raise ShapeError("this input block takes one tensor; a pair needs a late-fusion block")
        check_image(x, self.in_channels)
        out: torch.Tensor = self.layers(x)
        return out


class LateFusionBlock(nn.Module):
    """Two standard input blocks, one per input, their outputs concatenated (64 channels).

    Args:
        in_channels: channels of the two inputs, e.g. ``(1, 3)`` for gray + flow.

    Shape:
        ((B, C1, H, W), (B, C2, H, W)) -> (B, 64, feature_size(H), feature_size(W)).
    """

    def __init__(self, in_channels: tuple[int, int]) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.first, self.second = InputBlock(in_channels[0]), InputBlock(in_channels[1])
        self.out_channels = 2 * BLOCK_CHANNELS

    def forward(self, x: Inputs) -> torch.Tensor:
        if isinstance(x, torch.Tensor) or len(x) != 2:
            raise ShapeError("a late-fusion block takes a pair of tensors")
        return torch.cat([self.first(x[0]), self.second(x[1])], dim=1)


def make_input_block(in_channels: int | tuple[int, int]) -> InputBlock | LateFusionBlock:
    """A standard/early-fusion block for an int, a late-fusion block for a pair of channel counts."""
    if isinstance(in_channels, int):
        return InputBlock(in_channels)
    return LateFusionBlock((int(in_channels[0]), int(in_channels[1])))


def check_image(x: torch.Tensor, channels: int) -> None:
    """Raise :class:`ShapeError` unless ``x`` is (B, channels, H, W)."""
    if x.ndim != 4 or x.shape[1] != channels:
        raise ShapeError(f"expected a (B, {channels}, H, W) tensor, got {tuple(x.shape)}")


def image_size(x: Inputs) -> tuple[int, int]:
    """(H, W) of an input: one tensor or a pair with the same trailing size."""
    tensors = [x] if isinstance(x, torch.Tensor) else list(x)
    sizes = {tuple(t.shape[-2:]) for t in tensors}
    if len(sizes) != 1:
        raise ShapeError(f"fused inputs differ in size: {sorted(sizes)}")
    h, w = sizes.pop()
    return int(h), int(w)


def crop_to(y: torch.Tensor, height: int, width: int, offset: int = CROP_OFFSET) -> torch.Tensor:
    """Crop (..., H', W') to (..., height, width) from ``offset`` pixels in; zero-pad if short.

    Example:
        >>> crop_to(torch.zeros(1, 2, 312, 412), 300, 400).shape
        torch.Size([1, 2, 300, 400])
    """
    y = y[..., offset:offset + height, offset:offset + width]
    short_h, short_w = height - y.shape[-2], width - y.shape[-1]
    if short_h > 0 or short_w > 0:
        y = F.pad(y, (0, max(short_w, 0), 0, max(short_h, 0)))
    return y


class Upsample(nn.Module):
    """Transposed conv (2 x 16 x 16, stride 4, no bias) cropped back to the input size.

    Shape:
        (B, in_channels, h, w) and the target (H, W) -> (B, 2, H, W) logits.
    """

    def __init__(self, in_channels: int = 64) -> None:
        super().__init__()
        self.deconv = nn.ConvTranspose2d(in_channels, 2, UPSAMPLE_KERNEL, stride=UPSAMPLE_STRIDE, bias=False)

    def forward(self, x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        return crop_to(self.deconv(x), *size)


def head_1x1(in_channels: int, out_channels: int = 64) -> nn.Sequential:
    """A 1x1 convolution followed by ReLU (the stand-in for a fully connected layer)."""
    return nn.Sequential(nn.Conv2d(in_channels, out_channels, 1), nn.ReLU(inplace=True))
