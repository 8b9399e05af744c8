"""The one image resize of the project: what the policy applies to its inputs and the resize tool writes."""

from __future__ import annotations

import math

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


def random_shift(
    images: Tensor, pad: int, generator: torch.Generator | None = None, vertical_only: bool = False
) -> Tensor:
    """(N, C, H, W) images each translated by a random whole number of pixels in [-pad, pad] per axis (rows only
    with ``vertical_only``).

    DrQ's augmentation (Kostrikov et al. 2020): pad by replicating the edge, crop back to H x W at a random
    offset. A conv encoder trained from scratch on a few dozen scenes otherwise memorises where things sit in
    each training image instead of learning to find them.
    """
    if pad == 0:
        return images
    n, _, h, w = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    offsets = torch.randint(0, 2 * pad + 1, (n, 2), generator=generator, device=images.device)
    if vertical_only:
        offsets[:, 1] = pad
    rows = offsets[:, 0, None] + torch.arange(h, device=images.device)  # (N, H)
    cols = offsets[:, 1, None] + torch.arange(w, device=images.device)  # (N, W)
    batch = torch.arange(n, device=images.device)[:, None, None]
    # (N, H, W, C) gathered from padded (N, C, H + 2p, W + 2p)
    out = padded.permute(0, 2, 3, 1)[batch, rows[:, :, None], cols[:, None, :]]
    return out.permute(0, 3, 1, 2)


def yaw_shift_pixels(yaw: Tensor, width: int, fov_deg: float) -> Tensor:
    """Columns by which turning a pinhole camera (horizontal field of view ``fov_deg``, ``width`` px) left by ``yaw``
    (rad) moves what was at the image centre to the right: ``f tan(yaw)``."""
    return width / 2 / math.tan(math.radians(fov_deg) / 2) * torch.tan(yaw)


def horizontal_shift(images: Tensor, pixels: Tensor) -> Tensor:
    """(N, C, H, W) images each moved ``pixels`` (N,) columns to the right (fractional: bilinear), the vacated
    columns filled by replicating the edge."""
    n, _, h, w = images.shape
    if pixels.shape != (n,):
        raise ValueError(f"pixels must have shape ({n},), got {tuple(pixels.shape)}")
    theta = torch.zeros(n, 2, 3, device=images.device, dtype=images.dtype)
    theta[:, 0, 0] = theta[:, 1, 1] = 1.0
    theta[:, 0, 2] = -2.0 * pixels.to(images.dtype) / w  # output column u samples input column u - pixels
    grid = F.affine_grid(theta, [n, 1, h, w], align_corners=False)
    return F.grid_sample(images, grid, mode="bilinear", padding_mode="border", align_corners=False)
