"""Random-shift augmentation (``--policy.image_shift``): whole-pixel translations in training, nothing at inference."""

from __future__ import annotations

import pytest
import torch

from lerobot_emma.images import random_shift
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import EmmaModel


def test_each_image_is_its_edge_padded_self_translated_by_at_most_pad_pixels() -> None:
    pad, generator = 3, torch.Generator().manual_seed(0)
    images = torch.rand(64, 2, 10, 12, generator=generator)
    shifted = random_shift(images, pad, generator)
    padded = torch.nn.functional.pad(images, (pad,) * 4, mode="replicate")
    seen = set()
    for image, out in zip(padded, shifted, strict=True):
        matches = [
            (dy, dx)
            for dy in range(2 * pad + 1)
            for dx in range(2 * pad + 1)
            if torch.equal(image[:, dy : dy + 10, dx : dx + 12], out)
        ]
        assert len(matches) == 1, "not a whole-pixel crop of the padded image"
        seen.add(matches[0])
    assert len(seen) > 20  # the offsets are drawn per image, over the whole (2 pad + 1)^2 range


def test_vertical_only_moves_rows_and_keeps_columns() -> None:
    """The navigation and phase heads' pitch augmentation (``transfer_ego_shift``): the horizon moves, nothing else."""
    image = torch.zeros(200, 1, 20, 20)
    image[:, 0, 10, 7] = 1.0
    out = random_shift(image, 3, torch.Generator().manual_seed(1), vertical_only=True)
    rows, cols = torch.nonzero(out[:, 0], as_tuple=True)[1:]
    assert set(cols.tolist()) == {7} and set(rows.tolist()) == set(range(7, 14))


def test_a_single_bright_pixel_moves_with_the_shift() -> None:
    image = torch.zeros(1, 1, 20, 20)
    image[0, 0, 10, 7] = 1.0
    out = random_shift(image, 2, torch.Generator().manual_seed(3))
    ((r, c),) = torch.nonzero(out[0, 0]).tolist()
    assert abs(r - 10) <= 2 and abs(c - 7) <= 2 and out.sum() == 1.0


def test_the_model_shifts_images_only_in_training_and_zero_disables_it() -> None:
    images = torch.rand(4, 3, 32, 32)
    assert random_shift(images, 0) is images
    model = EmmaModel(EmmaConfig(vision_backbone="convnet", backbone_stages=2, image_size=32, image_shift=4))
    model.eval()
    torch.testing.assert_close(model._images(images), model._images(images), rtol=0, atol=0)
    assert torch.equal(model._images(images), (images - model.image_mean) / model.image_std)
    model.train()
    assert not torch.equal(model._images(images), model._images(images))
    with pytest.raises(ValueError, match="image_shift must be >= 0"):
        EmmaConfig(image_shift=-1)
