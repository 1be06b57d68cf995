"""Training loss of the paper: softmax cross-entropy with not-liquid pixels weighted 0.1."""

from __future__ import annotations

from uwlpd.errors import ShapeError, require

require("torch", "models")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

NOT_LIQUID_WEIGHT = 0.1


def liquid_loss(
    logits: torch.Tensor, target: torch.Tensor, not_liquid_weight: float = NOT_LIQUID_WEIGHT,
) -> torch.Tensor:
    """Pixel-wise softmax cross-entropy, each not-liquid pixel's term scaled by ``not_liquid_weight``.

    As Caffe's gradient scaling: the weighted sum is divided by the number of pixels, not by the
    sum of the weights, so the weight really shrinks the not-liquid gradient.

    Args:
        logits: (B, 2, H, W) or (B, T, 2, H, W) float.
        target: (B, H, W) or (B, T, H, W) integer, 1 = liquid.

    Returns:
        Scalar loss.
    """
    if logits.ndim == 5:
        logits, target = logits.flatten(0, 1), target.flatten(0, 1)
    if logits.ndim != 4 or logits.shape[1] != 2 or target.shape != (logits.shape[0], *logits.shape[2:]):
        raise ShapeError(f"logits (B, 2, H, W) and target (B, H, W) expected, got {tuple(logits.shape)} "
                         f"and {tuple(target.shape)}")
    target = target.long()
    per_pixel = F.cross_entropy(logits, target, reduction="none")
    weights = torch.where(target == 1, 1.0, not_liquid_weight).to(per_pixel.dtype)
    return (per_pixel * weights).mean()


def liquid_confidence(logits: torch.Tensor) -> torch.Tensor:
    """Liquid confidence in [0, 1]: softmax over the class axis (-3), liquid channel.

    Shape:
        (..., 2, H, W) -> (..., H, W).
    """
    return torch.softmax(logits, dim=-3)[..., 1, :, :]
