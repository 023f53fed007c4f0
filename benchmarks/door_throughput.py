"""Agent steps per second and reset time of the Robosuite door environments, with and without distractions.

One fresh environment per row; each row times ``--resets`` seeded resets, then ``--warmup`` untimed and ``--steps``
timed steps of uniform random actions (every step includes the front-view render, 256x256 unless ``--sizes``). The
machine's load average is printed with each row: other processes on the same cores slow every wall-clock figure
down; the CPU time per step (this process, all threads) is the steadier number on a shared machine. The observation
is the paper's 144 px box of the 256 px frame, scaled to the render size (coresac-cpu: 72 of 128). Where both
qualities are timed, the fast row also gives how its frames differ from the default's along the same trajectory
(same seed, same actions): the mean absolute difference out of 255 and the share of pixels off by more than 8.

    python benchmarks/door_throughput.py                      # Panda, every setting, both render qualities
    python benchmarks/door_throughput.py --robot Jaco --quality fast --steps 100
    python benchmarks/door_throughput.py --settings color-lighting --sizes 256 128 96   # coresac-cpu's choice
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np

import distracting_envs  # noqa: F401  (headless GL default)
from distracting_envs.robosuite.door import RobosuiteDoorEnv
from distracting_envs.robosuite.settings import DOOR_SETTINGS


@dataclasses.dataclass
class Args:
    """Command-line arguments."""

    robot: str = "Panda"  # "Panda" or "Jaco"
    settings: tuple[str, ...] = tuple(DOOR_SETTINGS)  # door settings to time
    qualities: tuple[str, ...] = ("default", "fast")  # render qualities to time
    steps: int = 150  # timed steps per row
    warmup: int = 10  # untimed steps before timing
    resets: int = 5  # timed resets per row
    recolor_textures: bool = True  # the color distraction's texture patterns (False: tints, cheaper resets)
    sizes: tuple[int, ...] = (256,)  # render sizes (the paper's 256; coresac-cpu 128)


#: coresac.yml's door box (top, left, height, width) of the 256 px frame; scaled to each render size.
PAPER_CROP_BOX = (40, 32, 144, 144)


def parse_args() -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default=Args.robot)
    parser.add_argument("--settings", nargs="+", default=list(Args.settings), choices=list(DOOR_SETTINGS))
    parser.add_argument(
        "--quality", dest="qualities", nargs="+", default=list(Args.qualities), choices=["default", "fast"]
    )
    parser.add_argument("--steps", type=int, default=Args.steps)
    parser.add_argument("--warmup", type=int, default=Args.warmup)
    parser.add_argument("--resets", type=int, default=Args.resets)
    parser.add_argument("--tint-textures", dest="recolor_textures", action="store_false")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(Args.sizes), help="render sizes (default 256)")
    ns = parser.parse_args()
    return Args(
        **{**vars(ns), "settings": tuple(ns.settings), "qualities": tuple(ns.qualities), "sizes": tuple(ns.sizes)}
    )


def time_row(args: Args, setting_name: str, quality: str, size: int = 256) -> dict[str, float | np.ndarray]:
    """Build one environment and time its resets and steps; ``frames`` holds the images of the timed steps."""
    setting = DOOR_SETTINGS[setting_name]
    start = time.perf_counter()
    env = RobosuiteDoorEnv(
        args.robot,
        randomize_color_lighting=setting.color_lighting,
        randomize_camera=setting.camera,
        render_quality=quality,
        recolor_textures=args.recolor_textures,
        render_size=size,
        crop_box=[round(v * size / 256) for v in PAPER_CROP_BOX],
    )
    build_s = time.perf_counter() - start
    try:
        env.action_space.seed(0)
        reset_s = []
        for seed in range(args.resets):
            start = time.perf_counter()
            env.reset(seed=seed)
            reset_s.append(time.perf_counter() - start)
        for _ in range(args.warmup):
            env.step(env.action_space.sample())
        actions = [env.action_space.sample() for _ in range(args.steps)]
        frames = []
        start, cpu_start = time.perf_counter(), time.process_time()
        for action in actions:
            obs = env.step(action)[0]
            frames.append(obs["image"])
        steps_per_s = args.steps / (time.perf_counter() - start)
        # This process's CPU time (all its threads, llvmpipe's included): less sensitive to other processes.
        cpu_ms_per_step = 1000 * (time.process_time() - cpu_start) / args.steps
    finally:
        env.close()
    return {
        "build_s": build_s,
        "reset_mean_s": statistics.mean(reset_s),
        "reset_median_s": statistics.median(reset_s),
        "steps_per_s": steps_per_s,
        "cpu_ms_per_step": cpu_ms_per_step,
        "frames": np.stack(frames),
    }


def main() -> None:
    args = parse_args()
    print(
        f"robot={args.robot} steps={args.steps} resets={args.resets} recolor_textures={args.recolor_textures} "
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')} cpus={os.cpu_count()}"
    )
    header = (
        f"{'setting':<24}{'size':>5} {'quality':<9}{'steps/s':>9}{'cpu ms/step':>13}{'reset mean':>12}"
        f"{'reset median':>14}{'build':>8}{'load (1 min)':>14}{'vs default /255':>17}{'> 8':>7}"
    )
    print(header)
    print("-" * len(header))
    for setting_name in args.settings:
        for size in args.sizes:
            frames: dict[str, np.ndarray] = {}
            for quality in args.qualities:
                row = time_row(args, setting_name, quality, size)
                frames[quality] = row["frames"]  # type: ignore[assignment]
                difference = ""
                if quality != "default" and "default" in frames:
                    delta = np.abs(frames[quality].astype(np.int16) - frames["default"].astype(np.int16))
                    difference = f"{delta.mean():>17.2f}{100 * (delta.max(axis=-1) > 8).mean():>6.1f}%"
                print(
                    f"{setting_name:<24}{size:>5} {quality:<9}{row['steps_per_s']:>9.1f}{row['cpu_ms_per_step']:>13.1f}"
                    f"{row['reset_mean_s']:>11.3f}s"
                    f"{row['reset_median_s']:>13.3f}s{row['build_s']:>7.1f}s{os.getloadavg()[0]:>14.2f}{difference}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
