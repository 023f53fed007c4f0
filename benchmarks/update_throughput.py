"""Seconds per CoReSAC gradient update at the paper's configuration, with a per-phase breakdown.

The paper's update: 32 sequences x 32 steps, random 84x84 crops (of 100x100 frames, as the paper renders), the full
model sizes of appendix A, a 6-d action (cheetah). The replay buffer is filled with random frames, so no simulator
is needed.

    python benchmarks/update_throughput.py                       # default configuration: the authors' two-pass
                                                                 # sequential update, mixed_precision="auto"
    python benchmarks/update_throughput.py --mode joint          # the one-pass joint update
    python benchmarks/update_throughput.py --mixed-precision no  # fp32 (or bf16)
    python benchmarks/update_throughput.py --nchw                # NCHW convolutions instead of channels-last
    python benchmarks/update_throughput.py --device cuda         # on a GPU
    python benchmarks/update_throughput.py --all --threads 2     # every row below in one run; the last column is
                                                                 # the ratio to the in-run authors'-scheme row

The last line also gives the update's conv FLOPs per second as a share of a 2048x2048 matmul's rate in the same
threads and precision: how far the update is from the arithmetic limit.

``--all`` rows: the default configuration; sequential and joint in fp32 and (where the device has native bf16) bf16;
the default on the system's malloc (``SB3_CORE_MALLOC=system``: freed buffers go back to the kernel, see
``sb3_core/allocator.py``); and the **authors' scheme**: sequential, fp32, NCHW convolutions, per-tensor Adam and the
system's malloc, the structure of the authors' update. The last line states the default configuration's figure
against that row. Each row runs in a fresh process, so no row inherits another's heap or malloc settings.

Phases: ``sample`` (sequence sampling, host-to-device copy, crop), ``world_model`` (encoder + RSSM forward and the
world-model losses; in sequential mode also their backward, the model step and the second forward), ``critic``
(critic loss, the backward pass — which in joint mode also carries the world-model gradients — and the steps of the
model and critic optimizers), ``actor`` (actor, entropy coefficient and target update).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import statistics
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces

from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import get_device

from sb3_core import CoReSAC
from sb3_core.allocator import MALLOC_ENV
from sb3_core.precision import cpu_bf16_features, has_native_bf16



@dataclass
class Args:
    """Command-line options."""

    mode: str = "sequential"  # "sequential" (CoReSAC default, the authors' two-pass update) or "joint"
    mixed_precision: str = "auto"  # "auto" (default), "no" or "bf16"
    nchw: bool = False  # NCHW convolutions (the authors' layout) instead of channels-last
    updates: int = 5  # timed updates (after the warm-up ones)
    warmup: int = 2  # untimed updates first (allocator and oneDNN caches)
    frame_size: int = 100  # rendered frame side; 84x84 crops are taken from it
    episodes: int = 8  # synthetic episodes of 250 steps in the buffer
    device: str = "auto"
    threads: int = 0  # torch threads; 0 keeps torch's default
    all: bool = False  # every row of the module docstring


@dataclass(frozen=True)
class Row:
    """One configuration to time."""

    label: str
    mode: str
    mixed_precision: str
    channels_last: bool = True
    authors_adam: bool = False  # per-tensor Adam (the authors' optimizer) instead of the fused one
    system_malloc: bool = False  # leave glibc's malloc as it is (SB3_CORE_MALLOC=system)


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


def run_in_fresh_process(row: Row, args: Args) -> dict[str, float | str]:
    """:func:`run` in a new interpreter: malloc's settings and heap belong to a process, so each row gets its own."""
    with multiprocessing.get_context("spawn").Pool(1, initializer=_set_malloc, initargs=(row.system_malloc,)) as pool:
        return pool.apply(run, (row, args))


def _set_malloc(system: bool) -> None:
    """In the row's process, before its model is built: the system's malloc, or the kept heap (the default)."""
    if system:
        os.environ[MALLOC_ENV] = "system"
    else:
        os.environ.pop(MALLOC_ENV, None)


def run(row: Row, args: Args) -> dict[str, float | str]:
    if args.threads:
        th.set_num_threads(args.threads)
    th.manual_seed(0)
    policy_kwargs: dict = dict(features_extractor_kwargs=dict(channels_last=row.channels_last))
    if row.authors_adam:
        policy_kwargs["optimizer_kwargs"] = dict(foreach=False)
    model = CoReSAC(
        "CnnPolicy",
        FrameSpecEnv(args.frame_size),
        policy_kwargs=policy_kwargs,
        buffer_size=args.episodes * 250,
        gradient_steps=1,
        critic_model_update=row.mode,
        mixed_precision=row.mixed_precision,
        device=args.device,
        seed=0,
    )
    fill_buffer(model, args.episodes)
    model.set_logger(configure(None, []))
    for _ in range(args.warmup):
        model.train(gradient_steps=1, batch_size=32)
    model.phase_times = {}
    wall, cpu = [], []
    for _ in range(args.updates):
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        model.train(gradient_steps=1, batch_size=32)
        wall.append(time.perf_counter() - start_wall)
        cpu.append(time.process_time() - start_cpu)
    result: dict[str, float | str] = {"total": statistics.median(wall), "total_min": min(wall)}
    result["cpu_s"] = statistics.median(cpu)
    result.update({phase: statistics.median(times) for phase, times in model.phase_times.items()})
    result.update(device=str(model.device), precision=model.encoder_precision)
    result["conv_flops"] = conv_flops_per_update(model)
    result["peak_rss_gib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return result


def rows(args: Args, device: th.device) -> list[Row]:
    """The configurations to time: the command line's one, or with ``--all`` every row of the docstring."""
    if not args.all:
        layout = "NCHW" if args.nchw else "NHWC"
        return [Row(f"{args.mode}, {args.mixed_precision}, {layout}", args.mode, args.mixed_precision, not args.nchw)]
    table = [Row("default", "sequential", "auto")]
    precisions = ["no", "bf16"] if has_native_bf16(device) else ["no"]
    table += [Row(f"{mode} {precision}", mode, precision) for mode in ("sequential", "joint") for precision in precisions]
    table.append(Row("default, system malloc", "sequential", "auto", system_malloc=True))
    table.append(Row(AUTHORS_SCHEME, "sequential", "no", channels_last=False, authors_adam=True, system_malloc=True))
    return table


AUTHORS_SCHEME = "authors' scheme"


def conv_flops_per_update(model: CoReSAC) -> float:
    """FLOPs of the pixel encoder's convolutions in one update, counted from the layer shapes.

    Per image, a conv's forward is ``2 * H_out * W_out * C_out * C_in * k^2`` FLOPs; its backward twice that (input
    and weight gradients), less the first layer's input gradient (the pixels need none). The sequential update runs
    the encoder forward and backward twice (world-model step, then the critic's step on Theta), the joint once.
    """
    encoder = model.policy.features_extractor.encoder
    convs = [m for m in encoder.convs if isinstance(m, th.nn.Conv2d)]
    shapes: list[tuple[int, ...]] = []
    hooks = [conv.register_forward_hook(lambda mod, inp, out: shapes.append(tuple(out.shape))) for conv in convs]
    crop = model.policy.features_extractor.crop_size
    with th.no_grad():
        encoder(th.zeros(1, convs[0].in_channels, crop, crop, device=model.device))
    for hook in hooks:
        hook.remove()
    forward = [2.0 * out[2] * out[3] * c.out_channels * c.in_channels * c.kernel_size[0] * c.kernel_size[1]
               for c, out in zip(convs, shapes)]  # fmt: skip
    per_image = 3.0 * sum(forward) - forward[0]
    passes = 2 if model.critic_model_update == "sequential" else 1
    return passes * model.batch_size * model.sequence_length * per_image


def matmul_flops_per_second(dtype: th.dtype = th.float32, size: int = 2048, repeats: int = 5) -> float:
    """The rate of a ``size``-square matmul on this process's threads (the best of ``repeats``)."""
    a, b = th.randn(size, size, dtype=dtype), th.randn(size, size, dtype=dtype)
    a @ b  # warm-up
    best = min(_timed(lambda: a @ b) for _ in range(repeats))
    return 2.0 * size**3 / best


def _timed(fn) -> float:  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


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
    device = get_device(args.device)
    features = ", ".join(name for name, present in cpu_bf16_features().items() if present) or "no native bf16"
    print(f"torch {th.__version__}, {th.get_num_threads()} threads, CPU capability {th.backends.cpu.get_cpu_capability()} "
          f"({features}), {os.cpu_count()} CPUs, device {device}, load average before: {os.getloadavg()[0]:.2f}")  # fmt: skip
    if device.type == "cuda":
        print(f"GPU: {th.cuda.get_device_name(device)}")
    print("32 sequences x 32 steps, 84x84 crops of", f"{args.frame_size}x{args.frame_size} frames, paper model sizes\n")
    table = rows(args, device)
    results = [(row, run_in_fresh_process(row, args)) for row in table]
    baseline = next((r["total"] for row, r in results if row.label == AUTHORS_SCHEME), None)
    header = (f"{'configuration':>22} {'mode':>10} {'layout':>6} {'precision':>9} | {'s/update':>8} {'min':>6} {'CPU-s':>6} | "
              f"{'sample':>6} {'world_model':>11} {'critic':>6} {'actor':>6} | {'RSS GiB':>7} | {'vs authors':>10}")  # fmt: skip
    print(header)
    print("-" * len(header))
    for row, r in results:
        layout = "NHWC" if row.channels_last else "NCHW"
        ratio = f"{baseline / r['total']:9.2f}x" if baseline else f"{'':>10}"
        print(
            f"{row.label:>22} {row.mode:>10} {layout:>6} {r['precision']:>9} | {r['total']:8.2f} {r['total_min']:6.2f} "
            f"{r['cpu_s']:6.2f} | {r['sample']:6.3f} {r['world_model']:11.2f} {r['critic']:6.2f} {r['actor']:6.2f} | {r['peak_rss_gib']:7.2f} | {ratio}"
        )
    print("\nCPU-s: this process's CPU seconds per update; unlike wall time it barely changes when other processes "
          "share the cores, at least with --threads 1.")
    print(f"median of {args.updates} updates after {args.warmup} warm-up; RSS: each row's peak resident memory; load average after: "
          f"{os.getloadavg()[0]:.2f} (other processes share the CPU when it exceeds the threads)")  # fmt: skip
    row, first = results[0]
    layout = "NHWC" if row.channels_last else "NCHW"
    summary = (f"{row.label}: {first['total']:.2f} s/update ({row.mode}, {first['precision']}, {layout}) on "
               f"{device} with CPU capability {th.backends.cpu.get_cpu_capability()} ({features})")
    if baseline:
        summary += f"; {baseline / first['total']:.2f}x the in-run authors' scheme ({baseline:.2f} s/update)"
    if device.type == "cpu":
        # The distance to the limit: the update's conv FLOPs per second against a large matmul in the same threads
        # and precision (the convolutions are most of an update's arithmetic).
        dtype = th.bfloat16 if first["precision"] == "bf16" else th.float32
        matmul = matmul_flops_per_second(dtype)
        conv_rate = float(first["conv_flops"]) / float(first["total"])
        summary += (f"; convolutions {conv_rate / 1e9:.1f} GFLOP/s = {100 * conv_rate / matmul:.0f} % of a 2048^2 "
                    f"{str(dtype).removeprefix('torch.')} matmul ({matmul / 1e9:.1f} GFLOP/s, same threads)")
    print(summary)


if __name__ == "__main__":
    main()
