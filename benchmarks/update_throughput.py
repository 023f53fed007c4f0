"""Seconds per CoReSAC gradient update at the paper's configuration, with a per-phase breakdown.

The paper's update: 32 sequences x 32 steps, random 84x84 crops (of 100x100 frames, as the paper renders), the full
model sizes of appendix A, a 6-d action (cheetah). The replay buffer is filled with random frames, so no simulator
is needed. The authors' code takes 8.6 s per update on the 2-core reference machine (core-reference.md, 1.15).

    python benchmarks/update_throughput.py                       # default configuration (the authors' two-pass
                                                                 # sequential update, fp32, channels-last)
    python benchmarks/update_throughput.py --mode joint          # the one-pass joint update (the old default)
    python benchmarks/update_throughput.py --mixed-precision bf16
    python benchmarks/update_throughput.py --nchw                # NCHW convolutions instead of channels-last
    python benchmarks/update_throughput.py --all --threads 1     # sequential, joint, and sequential+NCHW (the
                                                                 # authors' scheme and layout) in one run; the
                                                                 # last column is the ratio to that in-run row

Phases: ``sample`` (sequence sampling, host-to-device copy, crop), ``world_model`` (encoder + RSSM forward and the
world-model losses; in sequential mode also their backward, the model step and the second forward), ``critic``
(critic loss, the backward pass — which in joint mode also carries the world-model gradients — and the steps of the
model and critic optimizers), ``actor`` (actor, entropy coefficient and target update).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces

from sb3_core import CoReSAC

AUTHORS_SECONDS_PER_UPDATE = 8.6  # wall seconds, idle machine, 2 threads
AUTHORS_CPU_SECONDS_PER_UPDATE = 14.6  # CPU seconds (user + sys) of the same measurement


@dataclass
class Args:
    """Command-line options."""

    mode: str = "sequential"  # "sequential" (CoReSAC default, the authors' two-pass update) or "joint"
    mixed_precision: str = "no"  # "no" or "bf16"
    nchw: bool = False  # NCHW convolutions (the authors' layout) instead of channels-last
    updates: int = 5  # timed updates (after the warm-up ones)
    warmup: int = 2  # untimed updates first (allocator and oneDNN caches)
    frame_size: int = 100  # rendered frame side; 84x84 crops are taken from it
    episodes: int = 8  # synthetic episodes of 250 steps in the buffer
    device: str = "auto"
    threads: int = 0  # torch threads; 0 keeps torch's default
    all: bool = False  # sequential, joint and sequential+NCHW rows (with --mixed-precision bf16 also the bf16 ones)


class FrameSpecEnv(gym.Env):
    """Only the spaces of a DCS cheetah env (100x100 RGB, 6-d action); never stepped by the benchmark."""

    def __init__(self, size: int):
        self.observation_space = spaces.Box(0, 255, (size, size, 3), dtype=np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, dtype=np.uint8), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, dtype=np.uint8), 0.0, False, False, {}


def fill_buffer(model: CoReSAC, episodes: int, episode_length: int = 250) -> None:
    rng = np.random.default_rng(0)
    buffer = model.replay_buffer
    obs_shape = buffer.observations.shape[2:]
    for _ in range(episodes):
        for t in range(episode_length):
            done = np.array([t == episode_length - 1])
            buffer.add(
                rng.integers(0, 256, (1, *obs_shape), dtype=np.uint8),
                None,
                rng.uniform(-1, 1, (1, 6)).astype(np.float32),
                rng.normal(size=1).astype(np.float32),
                done,
                [{"TimeLimit.truncated": bool(done[0])}],
            )


def run(mode: str, mixed_precision: str, channels_last: bool, args: Args) -> dict[str, float]:
    th.manual_seed(0)
    model = CoReSAC(
        "CnnPolicy",
        FrameSpecEnv(args.frame_size),
        policy_kwargs=dict(features_extractor_kwargs=dict(channels_last=channels_last)),
        buffer_size=args.episodes * 250,
        gradient_steps=1,
        critic_model_update=mode,
        mixed_precision=mixed_precision,
        device=args.device,
        seed=0,
    )
    fill_buffer(model, args.episodes)
    model.set_logger(__import__("stable_baselines3.common.logger", fromlist=["configure"]).configure(None, []))
    for _ in range(args.warmup):
        model.train(gradient_steps=1, batch_size=32)
    model.phase_times = {}
    wall, cpu = [], []
    for _ in range(args.updates):
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        model.train(gradient_steps=1, batch_size=32)
        wall.append(time.perf_counter() - start_wall)
        cpu.append(time.process_time() - start_cpu)
    result = {"total": statistics.median(wall), "total_min": min(wall), "cpu_s": statistics.median(cpu)}
    result.update({phase: statistics.median(times) for phase, times in model.phase_times.items()})
    result["device"] = str(model.device)  # type: ignore[assignment]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for name, default in vars(Args()).items():
        if isinstance(default, bool):
            parser.add_argument(f"--{name.replace('_', '-')}", action="store_true")
        else:
            parser.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default)
    args = Args(**vars(parser.parse_args()))
    if args.threads:
        th.set_num_threads(args.threads)
    configs = [(args.mode, args.mixed_precision, not args.nchw)]
    if args.all:
        configs = [("sequential", "no", True), ("joint", "no", True), ("sequential", "no", False)]
        configs += [("sequential", "bf16", True), ("joint", "bf16", True)] if args.mixed_precision == "bf16" else []
    print(f"torch {th.__version__}, {th.get_num_threads()} threads, CPU capability {th.backends.cpu.get_cpu_capability()}, "
          f"{os.cpu_count()} CPUs, load average before: {os.getloadavg()[0]:.2f}")  # fmt: skip
    print("32 sequences x 32 steps, 84x84 crops of", f"{args.frame_size}x{args.frame_size} frames, paper model sizes\n")
    reference = "authors' row" if args.all else "vs 8.6 s"
    header = f"{'mode':>10} {'layout':>6} {'precision':>9} | {'s/update':>8} {'min':>6} {'CPU-s':>6} | {'sample':>6} {'world_model':>11} {'critic':>6} {'actor':>6} | {reference:>12}"
    print(header)
    print("-" * len(header))
    results = [(config, run(*config, args)) for config in configs]
    # With --all, ratios are to the in-run sequential NCHW row (the authors' scheme and layout); else to 8.6 s.
    baseline = next((r["total"] for c, r in results if c == ("sequential", "no", False)), AUTHORS_SECONDS_PER_UPDATE)
    for (mode, precision, channels_last), r in results:
        layout = "NHWC" if channels_last else "NCHW"
        print(
            f"{mode:>10} {layout:>6} {precision:>9} | {r['total']:8.2f} {r['total_min']:6.2f} {r['cpu_s']:6.2f} | {r['sample']:6.3f} "
            f"{r['world_model']:11.2f} {r['critic']:6.2f} {r['actor']:6.2f} | {baseline / r['total']:11.2f}x"
        )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"\nCPU-s: this process's CPU seconds per update (the authors' update: {AUTHORS_CPU_SECONDS_PER_UPDATE} CPU-s); "
          "unlike wall time it barely changes when other processes share the cores, at least with --threads 1.")
    print(f"median of {args.updates} updates after {args.warmup} warm-up; device {r['device']}; peak RSS {peak:.1f} GiB; "
          f"load average after: {os.getloadavg()[0]:.2f} (other processes share the CPU when it exceeds the threads)")  # fmt: skip


if __name__ == "__main__":
    main()
