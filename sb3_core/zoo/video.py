"""Write a video of one episode: the camera frame, beside it the observation the agent sees, and its gating mask.

    python -m sb3_core.zoo.video --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1 --out ep.mp4
    python -m sb3_core.zoo.video --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 --model run/best_model.zip \\
        --split train --out ep.gif

Panels, left to right: the env's full render (``render_mode="rgb_array"``), the observation (with CoReSAC's centre
crop, the part the encoder sees when acting, outlined), and the gating network's mask over that crop when the model
has one (``features_extractor_kwargs=dict(gating=True)``). ``.gif`` needs nothing extra; ``.mp4`` needs
``imageio-ffmpeg``. A progress bar on stderr shows the steps played and the return so far (``--no-progress`` turns it
off).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sb3_core.zoo import protocol
from sb3_core.zoo.cli import KeyValues, add_num_threads_argument, check_env_id, fail, set_num_threads
from sb3_core.zoo.config_files import ConfigError
from sb3_core.zoo.runs import accepts_kwarg, load_model, resolve_model, run_policy_kwargs, run_settings

PROG = "sb3_core.zoo.video"
#: Smallest panel height of the video.
MIN_HEIGHT = 240
#: Label and crop-outline colour (RGB), and the dark outline drawn under the labels so they read on any background
#: (yellow alone nearly vanishes on the green and bright DAVIS frames).
LABEL_COLOR = (255, 255, 0)
OUTLINE_COLOR = (0, 0, 0)


def draw_label(image: np.ndarray, text: str, origin: tuple[int, int] = (4, 14), scale: float = 0.4) -> None:
    """Write ``text`` on ``image`` (in place) in :data:`LABEL_COLOR` over a 2-pixel dark outline."""
    import cv2

    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(image, text, origin, font, scale, OUTLINE_COLOR, 3, cv2.LINE_AA)
    cv2.putText(image, text, origin, font, scale, LABEL_COLOR, 1, cv2.LINE_AA)


def _image_of(obs: Any) -> np.ndarray:
    """The HWC uint8 image of one channels-first observation (or of a Dict's image entry); of stacked frames
    (``frame_stack``: 3k channels, newest last), the newest."""
    if isinstance(obs, dict):
        obs = next(v for v in obs.values() if np.asarray(v).dtype == np.uint8 and np.asarray(v).ndim == 3)
    obs = np.asarray(obs)
    if obs.shape[0] > 3 and obs.shape[0] % 3 == 0:
        obs = obs[-3:]
    return np.ascontiguousarray(np.transpose(obs, (1, 2, 0)))


def _crop_size(model: Any) -> int | None:
    return getattr(getattr(model.policy, "features_extractor", None), "crop_size", None)


def gating_mask(model: Any, obs: Any) -> np.ndarray | None:
    """The gating mask ``(S, S)`` in [0, 1] for a batched observation, or ``None`` when the model has no gate."""
    import torch as th

    extractor = getattr(model.policy, "features_extractor", None)
    if extractor is None or getattr(getattr(extractor, "encoder", None), "gate", None) is None:
        return None
    tensor, _ = model.policy.obs_to_tensor(obs)
    with th.no_grad():
        return extractor.gating_masks(tensor)[0].cpu().numpy()


def compose(frame: np.ndarray | None, observation: np.ndarray, crop: int | None, mask: np.ndarray | None) -> np.ndarray:
    """One video frame: panels scaled to a common height (nearest-neighbour, so pixels stay visible), labelled."""
    import cv2

    # At least 240 rows, so 64x64 observations and the labels stay legible.
    height = max(frame.shape[0] if frame is not None else observation.shape[0], MIN_HEIGHT)
    panels = []

    def add(image: np.ndarray, label: str) -> None:
        scale = height / image.shape[0]
        resized = cv2.resize(image, (round(image.shape[1] * scale), height), interpolation=cv2.INTER_NEAREST)
        resized = np.ascontiguousarray(resized)
        draw_label(resized, label)
        panels.append(resized)

    if frame is not None:
        add(frame, "camera")
    shown = observation.copy()
    if crop is not None and crop < min(observation.shape[:2]):
        top, left = (observation.shape[0] - crop) // 2, (observation.shape[1] - crop) // 2
        cv2.rectangle(shown, (left, top), (left + crop - 1, top + crop - 1), LABEL_COLOR, 1)
    add(shown, "agent input")
    if mask is not None:
        add(np.repeat((np.clip(mask, 0, 1) * 255).astype(np.uint8)[..., None], 3, axis=2), "gating mask")
    return np.concatenate(panels, axis=1)


def record_episode(
    model: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    seed: int = 0,
    max_steps: int | None = None,
    deterministic: bool = True,
    frame_stack: int | None = None,
    progress: bool = False,
) -> tuple[list[np.ndarray], float, int]:
    """Play one episode and return its composed frames, its return and the env's ``render_fps``.

    :param model: a loaded model.
    :param env_id: the ID to play.
    :param env_kwargs: its kwargs (``render_mode`` is set to ``rgb_array`` when the env supports it).
    :param seed: env seed.
    :param max_steps: stop earlier than the episode's end.
    :param deterministic: deterministic actions.
    :param frame_stack: frames the model sees stacked (its run's ``frame_stack``; None: one); the video shows the
        newest.
    :param progress: show a progress bar (stderr) of the steps played and the return so far.
    """
    from tqdm import tqdm

    from sb3_core.zoo.evaluate import make_env

    kwargs = dict(env_kwargs)
    if accepts_kwarg(env_id, "render_mode"):
        kwargs["render_mode"] = "rgb_array"
    env = make_env(env_id, kwargs, seed, frame_stack)
    frames, total = [], 0.0
    fps = int(env.get_attr("metadata")[0].get("render_fps") or 25)
    known = [n for n in (max_steps, getattr(env.get_attr("spec")[0], "max_episode_steps", None)) if n]
    # Rendering the camera frame makes an episode take tens of seconds on a CPU: show that it is moving.
    bar = tqdm(total=min(known) if known else None, desc="video", unit="step", disable=not progress, file=sys.stderr)
    try:
        obs = env.reset()
        state, start = None, np.ones((1,), dtype=bool)
        crop = _crop_size(model)
        for _ in range(max_steps or 10**9):
            raw = env.get_images()[0] if kwargs.get("render_mode") else None
            first = {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]
            frames.append(compose(raw, _image_of(first), crop, gating_mask(model, obs)))
            action, state = model.predict(obs, state=state, episode_start=start, deterministic=deterministic)
            obs, reward, done, _ = env.step(action)
            total += float(reward[0])
            start = done
            bar.set_postfix_str(f"return {total:.1f}", refresh=False)
            bar.update(1)
            if done[0]:
                break
    finally:
        bar.close()
        env.close()
    return frames, total, fps


def write_video(frames: list[np.ndarray], path: str | Path, fps: int) -> Path:
    """Write frames as ``.gif`` (Pillow) or ``.mp4`` (imageio-ffmpeg).

    :raises ConfigError: an unsupported suffix, or ``.mp4`` without imageio-ffmpeg.
    """
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # imageio takes a list[ArrayLike], which a list[np.ndarray] is not to mypy (a list's item type is invariant).
    images: list[ArrayLike] = [*frames]
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, images, duration=1000.0 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            message = "writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); or use --out x.gif"
            raise ConfigError(message) from None
        # Even sides for H.264; macro_block_size=1 keeps imageio from resizing.
        images = [np.pad(f, ((0, f.shape[0] % 2), (0, f.shape[1] % 2), (0, 0))) for f in frames]
        imageio.mimsave(path, images, fps=fps, macro_block_size=1)
    else:
        raise ConfigError(f"--out {path}: use a .mp4 or .gif file name")
    return path


def run(argv: list[str] | None = None) -> Path:
    """Record as the command line says; return the video's path."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="coresac")
    parser.add_argument("--env", required=True, help="ID to play")
    parser.add_argument("--train-env", default=None, help="ID the run was trained on, if not --env")
    parser.add_argument("-f", "--folder", default="logs")
    parser.add_argument("--exp-id", type=int, default=0)
    parser.add_argument("--model", default=None, help="a model .zip (instead of -f/--exp-id)")
    parser.add_argument("--load-best", action="store_true")
    parser.add_argument("--load-checkpoint", type=int, default=None)
    parser.add_argument(
        "--split", default=None, help=f"video split (default: {protocol.EVAL_SPLIT} when the env has splits)"
    )
    parser.add_argument("-o", "--out", default="episode.mp4", help=".mp4 or .gif")
    parser.add_argument("-n", "--max-steps", type=int, default=None, help="stop after this many agent steps")
    parser.add_argument("--fps", type=int, default=None, help="default: the env's render_fps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stochastic", action="store_true")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--env-kwargs", type=str, nargs="+", action=KeyValues)
    parser.add_argument("--gym-packages", nargs="+", default=[])
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_num_threads_argument(parser)
    args = parser.parse_args(argv)
    set_num_threads(args.num_threads)
    check_env_id(PROG, args.env, args.gym_packages)
    try:
        run, model_path = resolve_model(args)
        settings = run_settings(run)
        env_kwargs = {**(settings["env_kwargs"] or {}), **(args.env_kwargs or {})}
        if args.split is not None and not accepts_kwarg(args.env, "split"):
            raise ConfigError(f"--split {args.split}: {args.env} has no video splits")
        if accepts_kwarg(args.env, "split"):
            env_kwargs["split"] = args.split or protocol.EVAL_SPLIT
        model = load_model(args.algo, model_path, args.device, run_policy_kwargs(settings))
        frames, total, fps = record_episode(
            model,
            args.env,
            env_kwargs,
            args.seed,
            args.max_steps,
            not args.stochastic,
            settings["frame_stack"],
            progress=not args.no_progress,
        )
        out = write_video(frames, args.out, args.fps or fps)
    except ConfigError as e:
        fail(PROG, str(e))
    print(f"wrote {out}: {len(frames)} frames, episode return {total:.1f}")
    return out


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-video``)."""
    run(argv)


if __name__ == "__main__":
    main()
