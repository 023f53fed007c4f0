"""Where background videos come from: a DAVIS 2017 folder, or built-in procedural videos that need no download.

Both sources hand out whole videos as ``(frames, size, size, 3)`` uint8 arrays already resized to the skybox texture
size, and cache them, so a video is decoded and resized once per process, not at every reset.
"""

from __future__ import annotations

import abc
import collections
import os
import warnings
from collections.abc import Sequence

import cv2
import numpy as np

from distracting_envs.dcs.videos import DAVIS_SPLITS, canonical_split

#: Environment variable naming the DAVIS folder that holds one sub-folder of JPEG frames per video,
#: i.e. ``.../DAVIS/JPEGImages/480p``.
DAVIS_PATH_ENV_VAR = "DCS_DAVIS_PATH"

#: Cache budget per source: decoded videos beyond it are evicted, least recently used first.
DEFAULT_CACHE_BYTES = 2 * 1024**3

_FRAME_SUFFIXES = (".jpg", ".jpeg")


class VideoSource(abc.ABC):
    """Base class: named videos, loaded once at a given square size and cached (LRU, bounded in bytes).

    :param cache_bytes: how many bytes of decoded videos to keep.
    """

    def __init__(self, cache_bytes: int = DEFAULT_CACHE_BYTES) -> None:
        self._cache: collections.OrderedDict[tuple[str, int], np.ndarray] = collections.OrderedDict()
        self._cache_bytes = cache_bytes
        self.decode_count = 0  # videos decoded so far; lets tests check that caching works

    @abc.abstractmethod
    def names(self, split: str) -> tuple[str, ...]:
        """The ordered video list of a split."""

    def load(self, name: str, size: int) -> np.ndarray:
        """All frames of video ``name`` as a read-only ``(frames, size, size, 3)`` uint8 array."""
        key = (name, int(size))
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        frames = self._decode(name, int(size))
        frames.setflags(write=False)
        self.decode_count += 1
        self._cache[key] = frames
        while len(self._cache) > 1 and sum(v.nbytes for v in self._cache.values()) > self._cache_bytes:
            self._cache.popitem(last=False)
        return frames

    @abc.abstractmethod
    def _decode(self, name: str, size: int) -> np.ndarray:
        """Read or generate all frames of one video at ``size``×``size``."""


class DavisVideoSource(VideoSource):
    """Videos read from a DAVIS 2017 folder laid out as ``<path>/<video>/<frame>.jpg``.

    Frames are read in sorted file-name order (DAVIS names them ``00000.jpg``, ``00001.jpg``, ...), converted to RGB and
    resized to the texture size (aspect ratio not kept, as in the suite).

    :param path: the folder holding one sub-folder per video (``.../DAVIS/JPEGImages/480p``).
    :param required_videos: video names that must be present; a missing one is an error at construction.
    :param cache_bytes: how many bytes of decoded videos to keep.
    """

    def __init__(
        self, path: str | os.PathLike, required_videos: Sequence[str] = (), cache_bytes: int = DEFAULT_CACHE_BYTES
    ):
        super().__init__(cache_bytes)
        self.path = os.path.abspath(os.path.expanduser(os.fspath(path)))
        if not os.path.isdir(self.path):
            raise FileNotFoundError(
                f"DAVIS background path {self.path!r} does not exist or is not a folder. Point "
                f"background_dataset_path (or ${DAVIS_PATH_ENV_VAR}) at DAVIS/JPEGImages/480p, or leave both unset "
                "to use the built-in procedural backgrounds."
            )
        present = {d for d in os.listdir(self.path) if os.path.isdir(os.path.join(self.path, d))}
        if not present:
            raise FileNotFoundError(f"DAVIS background path {self.path!r} contains no video folders.")
        missing = [v for v in required_videos if v not in present]
        if missing:
            raise FileNotFoundError(
                f"DAVIS background path {self.path!r} lacks {len(missing)} of the {len(required_videos)} videos "
                f"needed: {', '.join(missing)}."
            )

    def names(self, split: str) -> tuple[str, ...]:
        return DAVIS_SPLITS[canonical_split(split)]

    def frame_files(self, name: str) -> list[str]:
        """Sorted JPEG frame paths of one video; an error names the folder when there are none."""
        folder = os.path.join(self.path, name)
        if not os.path.isdir(folder):
            raise FileNotFoundError(f"DAVIS video folder {folder!r} does not exist.")
        files = sorted(f for f in os.listdir(folder) if f.lower().endswith(_FRAME_SUFFIXES))
        if not files:
            raise FileNotFoundError(f"DAVIS video folder {folder!r} holds no .jpg frames.")
        return [os.path.join(folder, f) for f in files]

    def _decode(self, name: str, size: int) -> np.ndarray:
        files = self.frame_files(name)
        frames = np.empty((len(files), size, size, 3), dtype=np.uint8)
        for i, file in enumerate(files):
            bgr = cv2.imread(file, cv2.IMREAD_COLOR)
            if bgr is None:
                raise OSError(f"Could not decode background frame {file!r} (not a readable JPEG).")
            # Bilinear, as the suite's cv2 path; the resize is done once per video and cached.
            resized = cv2.resize(bgr, (size, size), interpolation=cv2.INTER_LINEAR)
            cv2.cvtColor(resized, cv2.COLOR_BGR2RGB, dst=frames[i])
        return frames


class ProceduralVideoSource(VideoSource):
    """Built-in background videos, generated deterministically, so backgrounds work with no download.

    Each video is a colored 1/f-noise field (the amplitude spectrum of natural images falls off roughly as 1/f) that
    drifts and slowly evolves, with a few textured foreground blobs moving smoothly across it: smooth motion,
    natural-image-like statistics and occluding edges, like DAVIS clips. The train and validation splits have as many
    videos as DAVIS (60 and 30) and are generated from disjoint seeds, so validation backgrounds are held out.

    :param seed: base seed of the whole collection; the same seed always gives the same videos.
    :param base_size: resolution the videos are generated at, before resizing to the texture size.
    :param cache_bytes: how many bytes of generated videos to keep.
    """

    NUM_VIDEOS = {split: len(names) for split, names in DAVIS_SPLITS.items()}
    FRAME_RANGE = (50, 90)  # DAVIS 480p clips have roughly 25-100 frames

    def __init__(self, seed: int = 0, base_size: int = 256, cache_bytes: int = DEFAULT_CACHE_BYTES) -> None:
        super().__init__(cache_bytes)
        self.seed = seed
        self.base_size = base_size

    def names(self, split: str) -> tuple[str, ...]:
        split = canonical_split(split)
        return tuple(f"procedural-{split}-{i:02d}" for i in range(self.NUM_VIDEOS[split]))

    def _video_rng(self, name: str) -> np.random.Generator:
        try:
            _, split, number = name.rsplit("-", 2)
            split_id = {"train": 0, "validation": 1}[split]
            index = int(number)
        except (ValueError, KeyError):
            raise ValueError(f"{name!r} is not a procedural video name (e.g. 'procedural-train-00').") from None
        return np.random.default_rng([self.seed, split_id, index])

    def _decode(self, name: str, size: int) -> np.ndarray:
        frames = generate_video(self._video_rng(name), self.base_size)
        if size == self.base_size:
            return frames
        return np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_LINEAR) for f in frames])


def _noise_spectrum(rng: np.random.Generator, n: int, channels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitudes (1/f), random phases and per-frequency phase drift of ``channels`` noise fields of size ``n``."""
    ky = np.fft.fftfreq(n)[:, None]
    kx = np.fft.rfftfreq(n)[None, :]
    f = np.sqrt(kx**2 + ky**2)
    # Exponent 1.3, a little steeper than the 1/f of natural scenes, so the fields look like smooth
    # textures (foliage, water, crowds) rather than grain once resized onto the skybox.
    amplitude = 1.0 / np.maximum(f, 1.0 / n) ** 1.3
    amplitude[0, 0] = 0.0
    phase = rng.uniform(0, 2 * np.pi, (channels, n, n // 2 + 1))
    drift = rng.normal(0, 0.05, (channels, n, n // 2 + 1))
    return amplitude, phase, drift


def generate_video(rng: np.random.Generator, n: int) -> np.ndarray:
    """One procedural video of ``n``×``n`` RGB frames, drawn from ``rng`` (see :class:`ProceduralVideoSource`)."""
    num_frames = int(rng.integers(*ProceduralVideoSource.FRAME_RANGE, endpoint=True))
    ky = np.fft.fftfreq(n)[:, None]
    kx = np.fft.rfftfreq(n)[None, :]
    amplitude, phase, drift = _noise_spectrum(rng, n, 3)
    velocity = rng.normal(0, 1.0, 2)  # background drift in pixels per frame
    # Mostly a shared luminance component plus weaker chromatic ones: natural colors are strongly correlated.
    mixing = np.full((3, 3), rng.uniform(0.6, 1.0)) + rng.normal(0, 0.35, (3, 3))
    mean_color = rng.uniform(60, 190, 3)
    # Foreground blobs: each a textured ellipse moving along a smooth (sinusoidal) path.
    num_blobs = int(rng.integers(1, 4, endpoint=True))
    blob_amp, blob_phase, _ = _noise_spectrum(rng, n, num_blobs)
    blob_fields = np.fft.irfft2(blob_amp * np.exp(1j * blob_phase), s=(n, n))
    blob_fields /= blob_fields.std(axis=(1, 2), keepdims=True) + 1e-8
    blob_colors = rng.uniform(0, 255, (num_blobs, 3))
    blob_textures = blob_colors[:, None, None, :] + 25.0 * blob_fields[..., None]
    blob_centers = rng.uniform(0.2, 0.8, (num_blobs, 2)) * n
    blob_radii = rng.uniform(0.08, 0.25, (num_blobs, 2)) * n
    blob_paths = rng.uniform(0.05, 0.25, (num_blobs, 2)) * n
    blob_freqs = rng.uniform(0.02, 0.08, (num_blobs, 2))
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)

    frames = np.empty((num_frames, n, n, 3), dtype=np.uint8)
    scale = None
    spectrum = (amplitude * np.exp(1j * phase)).astype(np.complex64)
    # Per-frame phase rotation: a translation by `velocity` plus a slow evolution of every frequency.
    step = np.exp(1j * (drift - 2 * np.pi * (kx * velocity[0] + ky * velocity[1]))).astype(np.complex64)
    for t in range(num_frames):
        if t:
            spectrum *= step
        fields = np.fft.irfft2(spectrum, s=(n, n))
        image = np.tensordot(fields, mixing, axes=([0], [0]))  # (n, n, 3) colored noise
        if scale is None:  # one contrast for the whole video, so brightness does not flicker
            scale = 55.0 / (image.std() + 1e-8)
        image = image * scale + mean_color
        for b in range(num_blobs):
            cy, cx = blob_centers[b] + blob_paths[b] * np.sin(blob_freqs[b] * t * 2 * np.pi)
            inside = ((yy - cy) / blob_radii[b, 0]) ** 2 + ((xx - cx) / blob_radii[b, 1]) ** 2 <= 1.0
            image[inside] = blob_textures[b][inside]
        frames[t] = np.clip(image, 0, 255).astype(np.uint8)
    return frames


# One source per dataset per process: every env in a process (e.g. train and eval envs, or many test envs) shares the
# decoded-video cache instead of decoding the same videos again.
_shared_sources: dict[str, VideoSource] = {}


def default_video_source(
    background_dataset_path: str | os.PathLike | None, required_videos: Sequence[str]
) -> VideoSource:
    """The DAVIS folder given (or named by ``$DCS_DAVIS_PATH``), else the built-in procedural videos (with one warning).

    Sources are shared within a process, keyed by path, so their caches are too. The folder is checked for
    ``required_videos`` on every call, so a missing video is reported even when the folder was opened before.
    """
    path = background_dataset_path or os.environ.get(DAVIS_PATH_ENV_VAR) or None
    if path:
        key = os.path.abspath(os.path.expanduser(os.fspath(path)))
        fresh = DavisVideoSource(key, required_videos)  # validates the folder and the needed videos
        return _shared_sources.setdefault(key, fresh)
    _warn_procedural_once()
    return _shared_sources.setdefault("<procedural>", ProceduralVideoSource())


_warned_procedural = False


def _warn_procedural_once() -> None:
    global _warned_procedural
    if not _warned_procedural:
        _warned_procedural = True
        warnings.warn(
            f"No DAVIS path configured (background_dataset_path or ${DAVIS_PATH_ENV_VAR}): background distractions "
            "use the built-in procedural videos, not DAVIS. Results are not comparable to DAVIS-based numbers.",
            stacklevel=3,
        )
