"""Image cropping for CoRe: a random crop shared by every step of a sequence (training), a centre crop (acting).

Both work on uint8 tensors, before the conversion to float, so the gather moves a quarter of the bytes, and both are
one vectorised indexing operation on the tensor's device (no Python loop over sequences).
"""

from __future__ import annotations

import torch as th


def check_crop_size(size: int, height: int, width: int) -> None:
    """The check of every ``crop_size``, where each cropper is built (CoReSAC's features extractor, RADSAC's encoder
    and buffer) and at each crop: the window must fit the frames.

    :raises ValueError: naming the crop and the frames.
    """
    if not 0 < size <= min(height, width):
        raise ValueError(
            f"crop_size={size} must be in [1, {min(height, width)}] for {height}x{width} frames: render larger "
            "frames (the paper renders 100x100 and crops 84x84) or take a smaller crop"
        )


def random_sequence_crop(frames: th.Tensor, size: int, generator: th.Generator | None = None) -> th.Tensor:
    """Crop a random ``size x size`` window, one offset per sequence, the same for all its steps.

    :param frames: ``(N, T, C, H, W)`` images.
    :param size: side of the square crop.
    :param generator: optional torch generator for the offsets (default: torch's global RNG, seeded by SB3).
    :return: ``(N, T, C, size, size)`` crops (a new tensor).
    """
    n_seq, _, _, height, width = frames.shape
    check_crop_size(size, height, width)
    top = th.randint(0, height - size + 1, (n_seq,), device=frames.device, generator=generator)
    left = th.randint(0, width - size + 1, (n_seq,), device=frames.device, generator=generator)
    return crop_at(frames, top, left, size)


def crop_at(frames: th.Tensor, top: th.Tensor, left: th.Tensor, size: int) -> th.Tensor:
    """Crop ``frames[n, :, :, top[n]:top[n]+size, left[n]:left[n]+size]`` for every sequence ``n`` in one gather.

    :param frames: ``(N, T, C, H, W)`` images.
    :param top: ``(N,)`` row offsets.
    :param left: ``(N,)`` column offsets.
    :param size: side of the square crop.
    :return: ``(N, T, C, size, size)``.
    """
    steps = th.arange(size, device=frames.device)
    rows = (top[:, None] + steps)[:, :, None]  # (N, size, 1)
    cols = (left[:, None] + steps)[:, None, :]  # (N, 1, size)
    seq = th.arange(frames.shape[0], device=frames.device)[:, None, None]
    # Advanced indices separated by slices move to the front: (N, size, size, T, C). Made contiguous as
    # (N, T, size, size, C), the returned (N, T, C, size, size) view is channels-last per frame, the encoder's layout.
    crops = frames[seq, :, :, rows, cols]
    return crops.permute(0, 3, 1, 2, 4).contiguous().permute(0, 1, 4, 2, 3)


def center_crop(images: th.Tensor, size: int) -> th.Tensor:
    """Deterministic centre crop of the last two dimensions (used when acting and evaluating).

    :param images: ``(..., H, W)`` images.
    :param size: side of the square crop.
    """
    height, width = images.shape[-2:]
    check_crop_size(size, height, width)
    top, left = (height - size) // 2, (width - size) // 2
    return images[..., top : top + size, left : left + size]
