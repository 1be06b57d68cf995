"""Training loss of the paper: softmax cross-entropy with not-liquid pixels weighted 0.1 (and,
as an option, pixels the thermal camera does not see left out)."""

from __future__ import annotations

from uwlpd.errors import ShapeError, require

require("torch", "models")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

NOT_LIQUID_WEIGHT = 0.1


def liquid_loss(
    logits: torch.Tensor, label: torch.Tensor, not_liquid_weight: float = NOT_LIQUID_WEIGHT,
    valid: torch.Tensor | None = None,
) -> torch.Tensor:
    """Pixel-wise softmax cross-entropy, each not-liquid pixel's term scaled by ``not_liquid_weight``.

    As Caffe's gradient scaling: the weighted sum is divided by the number of pixels counted, not
    by the sum of the weights, so the weight really shrinks the not-liquid gradient. With
    ``valid``, pixels where it is 0 are not counted at all: their terms are left out of the sum
    and of the count (a batch without a valid pixel has loss 0).

    Args:
        logits: (B, 2, H, W) or (B, T, 2, H, W) float.
        label: (B, H, W) or (B, T, H, W) integer, 1 = liquid.
        not_liquid_weight: weight of the not-liquid pixels' terms (the paper: 0.1).
        valid: None (count every pixel: the paper), or the label's shape, nonzero = counted.

    Returns:
        Scalar loss.
    """
    if logits.ndim == 5:
        logits, label = logits.flatten(0, 1), label.flatten(0, 1)
        valid = None if valid is None else valid.flatten(0, 1)
    if logits.ndim != 4 or logits.shape[1] != 2 or label.shape != (logits.shape[0], *logits.shape[2:]):
        raise ShapeError(f"logits (B, 2, H, W) and label (B, H, W) expected, got {tuple(logits.shape)} "
                         f"and {tuple(label.shape)}")
    if valid is not None and valid.shape != label.shape:
        raise ShapeError(f"valid must have the label's shape {tuple(label.shape)}, got {tuple(valid.shape)}")
    label = label.long()
    per_pixel = F.cross_entropy(logits, label, reduction="none")
    weights = torch.where(label == 1, 1.0, not_liquid_weight).to(per_pixel.dtype)
    if valid is None:
        return (per_pixel * weights).mean()
    counted = (valid != 0).to(per_pixel.dtype)
    return (per_pixel * weights * counted).sum() / counted.sum().clamp(min=1.0)


def liquid_confidence(logits: torch.Tensor) -> torch.Tensor:
    """Liquid confidence in [0, 1]: softmax over the class axis (-3), liquid channel.

    Shape:
        (..., 2, H, W) -> (..., H, W).
    """
    return torch.softmax(logits, dim=-3)[..., 1, :, :]
