"""CPU cost of the door env's steps and resets at several render sizes, and what ``render_quality="fast"`` changes.

For each render size and quality, on ``Robosuite/door-panda-color-lighting-v0`` (or ``--env``): the CPU seconds of
a reset (mean of ``--resets``) and CPU milliseconds per step over ``--steps`` steps of zero actions and of uniform
random actions (``time.process_time``: this process only, so other processes on the machine change it little). At
each size the fast renderer's frames are compared with the default's along the same trajectory (same seed, same
actions): the mean absolute pixel difference, out of 255, and the share of pixels that differ by more than 8.

    python benchmarks/door_env_cost.py                       # sizes 256 (the paper's), 128 (coresac-cpu), 96
    python benchmarks/door_env_cost.py --sizes 128 --steps 500

The last line gives coresac-cpu's setting (128 px, fast) as a ratio to the paper's (256 px, default) in this run.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np
import torch as th

import distracting_envs  # noqa: F401  (registers the Robosuite/... IDs)

#: coresac.yml's door box (top, left, height, width) of the 256 px frame.
PAPER_CROP_BOX = (40, 32, 144, 144)


def trajectory(env_id: str, size: int, quality: str, actions: np.ndarray, seed: int) -> tuple[float, float, np.ndarray]:
    """Reset with ``seed`` and play ``actions``: the reset's CPU seconds, CPU ms per step and the frames seen."""
    # The paper's 144 px box of the 256 px frame, scaled to the size (coresac-cpu's [20, 16, 72, 72] at 128).
    box = [round(v * size / 256) for v in PAPER_CROP_BOX]
    env = gym.make(env_id, render_size=size, crop_box=box, render_quality=quality)
    try:
        start = time.process_time()
        obs, _ = env.reset(seed=seed)
        reset_s = time.process_time() - start
        frames = [obs["image"] if isinstance(obs, dict) else obs]
        start = time.process_time()
        for action in actions:
            obs, _, terminated, truncated, _ = env.step(action)
            frames.append(obs["image"] if isinstance(obs, dict) else obs)
            if terminated or truncated:
                break
        step_ms = 1e3 * (time.process_time() - start) / len(actions)
    finally:
        env.close()
    return reset_s, step_ms, np.stack(frames)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Robosuite/door-panda-color-lighting-v0")
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 128, 96], help="render sizes (default 256 128 96)")
    parser.add_argument("--steps", type=int, default=200, help="steps timed per trajectory (default 200)")
    parser.add_argument("--resets", type=int, default=3, help="resets timed per setting (default 3)")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    print(f"{args.env}; CPU capability {th.backends.cpu.get_cpu_capability()}, {os.cpu_count()} CPUs, "
          f"load average before: {os.getloadavg()[0]:.2f}")  # fmt: skip
    print(f"{'size':>4} {'quality':>7} | {'reset CPU-s':>11} | {'step CPU-ms zero':>16} {'random':>7} | "
          f"{'|fast-default| /255':>19} {'share > 8':>9}")  # fmt: skip
    costs: dict[tuple[int, str], float] = {}
    for size in args.sizes:
        frames: dict[str, np.ndarray] = {}
        for quality in ("default", "fast"):
            env = gym.make(args.env)
            shape = env.action_space.shape
            env.close()
            zero = np.zeros((args.steps, *shape), dtype=np.float32)
            # The same random actions at every size and quality: the two renderers see the same trajectory.
            random = np.random.default_rng(0).uniform(-1, 1, (args.steps, *shape)).astype(np.float32)
            resets = [trajectory(args.env, size, quality, zero[:1], seed)[0] for seed in range(args.resets)]
            _, zero_ms, _ = trajectory(args.env, size, quality, zero, seed=0)
            _, random_ms, frames[quality] = trajectory(args.env, size, quality, random, seed=0)
            costs[size, quality] = random_ms
            diff = ""
            if quality == "fast":
                delta = np.abs(frames["fast"].astype(np.int16) - frames["default"].astype(np.int16))
                diff = f"{delta.mean():19.2f} {100 * (delta.max(axis=-1) > 8).mean():8.1f}%"
            print(f"{size:4d} {quality:>7} | {np.mean(resets):11.2f} | {zero_ms:16.1f} {random_ms:7.1f} | {diff}")
    if (256, "default") in costs and (128, "fast") in costs:
        print(f"128 px fast (coresac-cpu): {costs[128, 'fast']:.1f} CPU-ms per random step, "
              f"{costs[256, 'default'] / costs[128, 'fast']:.2f}x fewer than 256 px default (the paper's, "
              f"{costs[256, 'default']:.1f}); load average after: {os.getloadavg()[0]:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
