"""What stacking frames costs pixel SAC: milliseconds per SB3 SAC gradient step (CnnPolicy, batch 256, 64x64 frames)
on one and on three stacked RGB frames, in one process and one torch thread, with the replay-sampling share.

    python benchmarks/sac_frame_stack_cost.py [--steps 10] [--threads 1]

Random observations stand in for the env (the update does not depend on what the pixels show).
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import SAC


class RandomPixels(gym.Env):
    """A 64x64 pixel env with ``channels`` uint8 channels (3 per stacked frame) and a 1-D action."""

    def __init__(self, channels: int) -> None:
        self.observation_space = gym.spaces.Box(0, 255, (channels, 64, 64), np.uint8)
        self.action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, False, False, {}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=10, help="timed gradient steps per configuration")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    print(
        f"torch {th.__version__}, CPU capability {th.backends.cpu.get_cpu_capability()}, "
        f"{args.threads} thread(s), load average {os.getloadavg()[0]:.1f}"
    )
    baseline = None
    for frames in (1, 3):
        model = SAC("CnnPolicy", RandomPixels(3 * frames), buffer_size=2000, batch_size=256, learning_starts=0)
        model.learn(300)  # fill the buffer past one batch and build the optimizers
        model.train(gradient_steps=1, batch_size=256)  # warm-up
        start = time.perf_counter()
        model.train(gradient_steps=args.steps, batch_size=256)
        step_ms = (time.perf_counter() - start) / args.steps * 1000
        start = time.perf_counter()
        for _ in range(args.steps):
            model.replay_buffer.sample(256)
        sample_ms = (time.perf_counter() - start) / args.steps * 1000
        baseline = baseline or step_ms
        print(
            f"{frames} frame(s): {step_ms:.0f} ms per gradient step ({step_ms / baseline:.2f}x one frame), "
            f"of which replay sampling {sample_ms:.0f} ms"
        )


if __name__ == "__main__":
    main()
