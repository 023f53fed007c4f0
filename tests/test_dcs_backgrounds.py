"""Background sources: the DAVIS folder loader (on generated folders), its errors, and the built-in videos."""

import os
import warnings

import cv2
import gymnasium as gym
import numpy as np
import pytest

from conftest import SMALL_RENDER
from distracting_envs.dcs import background_sources
from distracting_envs.dcs.background_sources import DavisVideoSource, ProceduralVideoSource, default_video_source
from distracting_envs.dcs.davis_layout import check_davis, write_synthetic_davis
from distracting_envs.dcs.videos import TRAIN_VIDEOS, VALIDATION_VIDEOS


def _write_colored_video(folder, colors_rgb, names=None):
    os.makedirs(folder, exist_ok=True)
    names = names or [f"{i:05d}.jpg" for i in range(len(colors_rgb))]
    for name, rgb in zip(names, colors_rgb):
        image = np.zeros((24, 40, 3), np.uint8)
        image[:] = rgb[::-1]  # OpenCV writes BGR
        cv2.imwrite(os.path.join(folder, name), image, [cv2.IMWRITE_JPEG_QUALITY, 100])


def test_davis_loader_reads_sorted_rgb_frames_resized(tmp_path):
    colors = [(250, 0, 0), (0, 250, 0), (0, 0, 250)]
    # Written out of order: the loader must sort by file name.
    _write_colored_video(tmp_path / "bear", [colors[2], colors[0], colors[1]], ["00002.jpg", "00000.jpg", "00001.jpg"])
    source = DavisVideoSource(tmp_path, ["bear"])
    frames = source.load("bear", 16)
    assert frames.shape == (3, 16, 16, 3) and frames.dtype == np.uint8
    for frame, rgb in zip(frames, colors):
        np.testing.assert_allclose(frame.reshape(-1, 3).mean(0), rgb, atol=6)


def test_davis_videos_are_decoded_once(tmp_path):
    write_synthetic_davis(tmp_path, TRAIN_VIDEOS[:4], num_frames=3, frame_shape=(24, 40))
    source = DavisVideoSource(tmp_path, TRAIN_VIDEOS[:4])
    first = source.load("bear", 16)
    assert source.load("bear", 16) is first
    assert source.decode_count == 1
    assert not first.flags.writeable
    env = gym.make("DCS/cartpole-swingup-dynamic-background-easy-v0", **SMALL_RENDER, background_dataset_path=tmp_path)
    shared = env.unwrapped._distractions["background"].source
    for _ in range(6):
        env.reset()
    assert shared.decode_count <= 4  # one decode per distinct video, not per reset
    env.close()


def test_missing_path_is_named(tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(FileNotFoundError, match="nowhere"):
        gym.make("DCS/cheetah-run-dynamic-background-easy-v0", background_dataset_path=missing)


def test_empty_path_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="contains no video folders"):
        DavisVideoSource(tmp_path, ["bear"])


def test_missing_videos_are_listed(tmp_path):
    write_synthetic_davis(tmp_path, ["bear", "boat"], num_frames=1, frame_shape=(24, 40))
    with pytest.raises(FileNotFoundError, match=r"lacks 2 of the 4 videos needed: bmx-bumps, boxing-fisheye") as error:
        gym.make("DCS/cheetah-run-static-background-easy-v0", background_dataset_path=tmp_path)
    assert str(tmp_path) in str(error.value)


def test_unreadable_frame_names_the_file(tmp_path):
    write_synthetic_davis(tmp_path, ["bear"], num_frames=2, frame_shape=(24, 40))
    broken = tmp_path / "bear" / "00001.jpg"
    broken.write_bytes(b"not a jpeg")
    with pytest.raises(OSError, match="00001.jpg"):
        DavisVideoSource(tmp_path, ["bear"]).load("bear", 16)


def test_video_folder_without_frames_is_reported(tmp_path):
    (tmp_path / "bear").mkdir()
    with pytest.raises(FileNotFoundError, match="holds no .jpg frames"):
        DavisVideoSource(tmp_path, ["bear"]).load("bear", 16)


def test_dataset_path_from_environment_variable(tmp_path, monkeypatch, davis_folder):
    monkeypatch.setenv("DCS_DAVIS_PATH", davis_folder)
    env = gym.make("DCS/cheetah-run-static-background-easy-v0", **SMALL_RENDER)
    _, info = env.reset(seed=0)
    assert info["background_video"] in TRAIN_VIDEOS[:4]
    env.close()
    val = gym.make("DCS/cheetah-run-static-background-easy-v0", **SMALL_RENDER, split="validation")
    _, info = val.reset(seed=0)
    assert info["background_video"] in VALIDATION_VIDEOS[:4]
    val.close()


def test_procedural_videos_are_deterministic_and_split_disjoint():
    a, b = ProceduralVideoSource(base_size=32), ProceduralVideoSource(base_size=32)
    assert len(a.names("train")) == 60 and len(a.names("validation")) == 30
    assert not set(a.names("train")) & set(a.names("validation"))
    np.testing.assert_array_equal(a.load("procedural-train-05", 32), b.load("procedural-train-05", 32))
    train, val = a.load("procedural-train-00", 32), a.load("procedural-validation-00", 32)
    assert not np.array_equal(train[0], val[0])
    # Smooth motion: consecutive frames are much closer than frames of different videos.
    step_change = np.abs(np.diff(train.astype(int), axis=0)).mean()
    assert step_change < 0.5 * np.abs(train[0].astype(int) - val[0].astype(int)).mean()
    assert 50 <= len(train) <= 90 and train.std() > 20


def test_procedural_spectrum_is_natural_image_like():
    frame = ProceduralVideoSource(base_size=128).load("procedural-train-03", 128)[0].mean(-1)
    power = np.abs(np.fft.fft2(frame - frame.mean())) ** 2
    f = np.sqrt(np.add.outer(np.fft.fftfreq(128) ** 2, np.fft.fftfreq(128) ** 2))
    bands = [power[(f > lo) & (f <= 2 * lo)].mean() for lo in (1 / 64, 1 / 32, 1 / 16, 1 / 8)]
    slopes = np.diff(np.log2(bands))  # per octave; natural images fall by ~4x (slope -2) per octave
    assert np.all(slopes < -1.0)


def test_built_in_source_warns_once(monkeypatch):
    monkeypatch.delenv("DCS_DAVIS_PATH", raising=False)
    monkeypatch.setattr(background_sources, "_warned_procedural", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = default_video_source(None, ["bear"])
        default_video_source(None, ["bear"])
    assert isinstance(first, ProceduralVideoSource)
    assert sum("procedural" in str(w.message) for w in caught) == 1


def test_check_davis_reports_presence_and_gaps(davis_folder, tmp_path):
    report = check_davis(davis_folder)
    assert not report.complete
    assert report.frames["bear"] == 6
    assert "walking" in report.missing["train"] and "bear" not in report.missing["train"]
    assert "8/60 videos present" in report.format()
    with pytest.raises(FileNotFoundError):
        check_davis(tmp_path / "none")
