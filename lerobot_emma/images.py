"""The one image resize of the project: what the policy applies to its inputs and the resize tool writes."""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor


def resize_to_height(images: Tensor, height: int) -> Tensor:
    """(..., C, H, W) float images to ``height`` rows, width keeping the aspect ratio (bilinear, antialiased).

    Identity when the images already have that height, so a dataset written at the training resolution is
    fed to the backbone unchanged.
    """
    if images.shape[-2] == height:
        return images
    width = max(1, round(images.shape[-1] * height / images.shape[-2]))
    lead = images.shape[:-3]
    flat = images.reshape(-1, *images.shape[-3:])
    out = F.interpolate(flat, size=(height, width), mode="bilinear", antialias=True, align_corners=False)
    return out.reshape(*lead, *out.shape[-3:])


def to_uint8_hwc(images: Tensor) -> Tensor:
    """(..., C, H, W) float images in [0, 1] to (..., H, W, C) uint8, rounded to the nearest level."""
    return (images.clamp(0.0, 1.0) * 255.0).round().to(torch.uint8).movedim(-3, -1)
