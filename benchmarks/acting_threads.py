"""Milliseconds per CoReSAC action (``predict`` on one observation) and per update, by torch thread count.

    python benchmarks/acting_threads.py                 # idle machine
    python benchmarks/acting_threads.py --load 1        # with one busy-looping process beside it

Each thread count runs in a fresh process (torch fixes its thread pool at first use). The models are the packaged
``coresac-cpu`` entry (64x64 frames, half-size RSSM) and the paper's (``coresac``, 100x100), without an env: the
observations are random frames, so only the policy's forward pass is timed. Prints the CPU capability torch
dispatches to and the load average before the run.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import time

CONFIGS = {
    "cpu": ("coresac-cpu", "DCS/cartpole-swingup-clean-v0"),
    "paper": ("coresac", "DCS/cheetah-run-dynamic-medium-v0"),
}


def measure(config: str, threads: int, actions: int, updates: int) -> dict:
    import gymnasium as gym
    import numpy as np
    import torch

    torch.set_num_threads(threads)
    from sb3_core import CoReSAC
    from sb3_core.zoo.hyperparams import load_hyperparams, split_hyperparams

    conf, env_id = CONFIGS[config]
    model_kwargs, run = split_hyperparams(load_hyperparams(env_id, conf_file=conf, check=False))
    size = run["env_kwargs"].get("height", 100)
    observation_space = gym.spaces.Box(0, 255, (3, size, size), np.uint8)
    action_dim = 1 if "cartpole" in env_id else 6

    class Frames(gym.Env):
        """Random frames of the config's size: only the policy is timed."""

        metadata = {"render_modes": []}

        def __init__(self) -> None:
            self.observation_space = observation_space
            self.action_space = gym.spaces.Box(-1, 1, (action_dim,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.observation_space.sample(), {}

        def step(self, action):
            return self.observation_space.sample(), 0.0, False, False, {}

    model_kwargs.update(buffer_size=2000, learning_starts=0)
    model = CoReSAC(env=Frames(), seed=0, **model_kwargs)
    obs = observation_space.sample()[None]
    state, start = None, np.ones(1, dtype=bool)
    for _ in range(10):
        _, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
    begin = time.perf_counter()
    for _ in range(actions):
        _, state = model.predict(obs, state=state, episode_start=np.zeros(1, dtype=bool), deterministic=True)
    act_ms = 1000 * (time.perf_counter() - begin) / actions
    update_s = None
    if updates:
        fill = model.batch_size * model.sequence_length + 10
        model.learning_starts = fill + 1  # collect without training
        model.learn(fill)
        model.train(gradient_steps=1, batch_size=model.batch_size)  # warm-up
        model.gradient_steps = updates
        begin = time.perf_counter()
        model.train(gradient_steps=updates, batch_size=model.batch_size)
        update_s = (time.perf_counter() - begin) / updates
    return {"config": config, "threads": threads, "act_ms": round(act_ms, 2), "update_s": update_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--actions", type=int, default=100)
    parser.add_argument("--updates", type=int, default=0, help="updates timed per row (0: acting only)")
    parser.add_argument("--load", type=int, default=0, help="busy-looping processes to run beside it")
    parser.add_argument("--row", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        config, threads = args.row.split(":")
        print(json.dumps(measure(config, int(threads), args.actions, args.updates)))
        return
    import torch

    print(
        f"torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}, "
        f"{os.cpu_count()} cores, load average before {os.getloadavg()[0]:.2f}, {args.load} busy process(es)"
    )
    busy = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(args.load)]
    for process in busy:
        process.start()
    try:
        for config in args.configs:
            for threads in args.threads:
                command = [
                    sys.executable,
                    __file__,
                    "--row",
                    f"{config}:{threads}",
                    "--actions",
                    str(args.actions),
                    "--updates",
                    str(args.updates),
                ]
                row = json.loads(
                    subprocess.run(command, capture_output=True, text=True, check=True).stdout.splitlines()[-1]
                )
                update = "-" if row["update_s"] is None else f"{row['update_s']:.3f} s"
                print(f"{config:>6} config, {threads} thread(s): {row['act_ms']:7.2f} ms/action, {update}/update")
    finally:
        for process in busy:
            process.terminate()


def _spin() -> None:
    while True:
        pass


if __name__ == "__main__":
    main()
