"""Shared fixtures: small, fast renders, synthetic DAVIS-layout folders, one torch thread, a payload's marker file."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

#: Constructor kwargs that keep DCS test renders cheap (no shadows or multisampling, 40 rows).
SMALL_RENDER = {"height": 40, "width": 40, "render_quality": "fast"}


@pytest.fixture(scope="session")
def davis_folder(tmp_path_factory):
    """A DAVIS-layout folder with the first 8 train and 8 validation videos, 6 small frames each."""
    from distracting_envs.dcs.davis_layout import write_synthetic_davis
    from distracting_envs.dcs.videos import TRAIN_VIDEOS, VALIDATION_VIDEOS

    path = tmp_path_factory.mktemp("davis") / "JPEGImages" / "480p"
    write_synthetic_davis(path, TRAIN_VIDEOS[:8] + VALIDATION_VIDEOS[:8], num_frames=6, frame_shape=(48, 64))
    return str(path)


@pytest.fixture
def one_torch_thread():
    """Run a test with one torch thread, restoring the setting afterwards.

    Tiny networks on a shared 2-core machine: with two intra-op threads they wait on each other (up to 20x slower).
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def marker(tmp_path: Path) -> Path:
    """The file a payload of the untrusted-input tests writes when its code runs (it must never appear)."""
    return tmp_path / "PAYLOAD_RAN"
