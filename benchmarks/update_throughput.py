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

``--config cpu`` times ``coresac-cpu``'s cartpole entry (16 x 16, 56x56 crops of 64x64 frames, the CPU model sizes);
``--config cpu-door`` its door entry (64x64 crops of the 72x72 box, two stride-2 convs, the 32-d proprioception
beside the image, a 7-d action) and then, in the same script, the cartpole entry's row again as the baseline of the
ratio on the last line:

    python benchmarks/update_throughput.py --config cpu-door --mixed-precision no --threads 1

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
import contextlib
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
from sb3_core.update import UpdateReport


@dataclass
class Args:
    """Command-line options."""

    config: str = "paper"  # "paper" (appendix A sizes, 32 x 32), "cpu" (coresac-cpu's cartpole entry) or "cpu-door"
    mode: str = "sequential"  # "sequential" (CoReSAC default, the authors' two-pass update) or "joint"
    mixed_precision: str = "auto"  # "auto" (default), "no" or "bf16"
    nchw: bool = False  # NCHW convolutions (the authors' layout) instead of channels-last
    updates: int = 5  # timed updates (after the warm-up ones); with --config cpu, updates per timed block
    blocks: int = 3  # --config cpu: timed blocks of --updates updates; the fastest block counts
    warmup: int = 2  # untimed updates first (allocator and oneDNN caches)
    frame_size: int = 0  # rendered frame side; 0: the config's (paper 100, crops 84; cpu 64, crops 56)
    episodes: int = 8  # synthetic episodes in the buffer (paper: 250 steps, cpu: 125)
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
    """Only the spaces of an env (cheetah: 100x100 RGB, 6-d action; cartpole at the CPU config: 64x64, 1-d; the door
    at the CPU config: a Dict of the 72x72 image and the 32-d proprioception, 7-d); never stepped by the benchmark."""

    def __init__(self, size: int, action_dim: int = 6, proprio_dim: int = 0):
        image = spaces.Box(0, 255, (size, size, 3), dtype=np.uint8)
        self.observation_space = (
            image
            if not proprio_dim
            else spaces.Dict({"image": image, "proprio": spaces.Box(-np.inf, np.inf, (proprio_dim,), dtype=np.float32)})
        )
        self.action_space = spaces.Box(-1.0, 1.0, (action_dim,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def fill_buffer(model: CoReSAC, episodes: int, episode_length: int = 250) -> None:
    rng = np.random.default_rng(0)
    buffer = model.replay_buffer
    action_dim = model.action_space.shape[0]

    def random_obs() -> np.ndarray | dict[str, np.ndarray]:
        if isinstance(buffer.observations, dict):
            return {
                "image": rng.integers(0, 256, (1, *buffer.observations["image"].shape[2:]), dtype=np.uint8),
                "proprio": rng.normal(size=(1, *buffer.observations["proprio"].shape[2:])).astype(np.float32),
            }
        return rng.integers(0, 256, (1, *buffer.observations.shape[2:]), dtype=np.uint8)

    for _ in range(episodes):
        for t in range(episode_length):
            done = np.array([t == episode_length - 1])
            buffer.add(
                random_obs(),
                None,
                rng.uniform(-1, 1, (1, action_dim)).astype(np.float32),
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


#: Per --config of ``zoo_configs/coresac-cpu.yml``: the entry timed, its episode length in agent steps (cartpole at
#: action repeat 8; the door's 500-step horizon), its action dimension and proprioception (0: image only).
CPU_CONFIGS: dict[str, tuple[str, int, int, int]] = {
    "cpu": ("DCS/cartpole-swingup-dynamic-medium-v0", 125, 1, 0),
    "cpu-door": ("Robosuite/door-panda-color-lighting-v0", 500, 7, 32),
}


def build_model(row: Row, args: Args) -> CoReSAC:
    """The model of a row: the paper's sizes on cheetah's spaces, or a ``coresac-cpu`` entry (:data:`CPU_CONFIGS`)."""
    policy_kwargs: dict = dict(features_extractor_kwargs=dict(channels_last=row.channels_last))
    if row.authors_adam:
        policy_kwargs["optimizer_kwargs"] = dict(foreach=False)
    common = dict(critic_model_update=row.mode, mixed_precision=row.mixed_precision, device=args.device, seed=0)
    if args.config == "paper":
        return CoReSAC(
            "CnnPolicy",
            FrameSpecEnv(args.frame_size or 100),
            policy_kwargs=policy_kwargs,
            buffer_size=args.episodes * 250,
            gradient_steps=1,
            **common,
        )
    from sb3_core.zoo.hyperparams import load_hyperparams, split_hyperparams

    env_id, episode_steps, action_dim, proprio_dim = CPU_CONFIGS[args.config]
    kwargs, run_settings = split_hyperparams(load_hyperparams(env_id, "coresac", conf_file="coresac-cpu"))
    env_kwargs = run_settings["env_kwargs"]
    size = args.frame_size or int(env_kwargs["crop_box"][2] if "crop_box" in env_kwargs else env_kwargs["height"])
    configured = kwargs.pop("policy_kwargs", {})
    extractor_kwargs = {**configured.get("features_extractor_kwargs", {}), **policy_kwargs["features_extractor_kwargs"]}
    policy_kwargs = {**configured, **policy_kwargs, "features_extractor_kwargs": extractor_kwargs}
    kwargs.update(common, buffer_size=args.episodes * episode_steps)
    return CoReSAC(env=FrameSpecEnv(size, action_dim, proprio_dim), policy_kwargs=policy_kwargs, **kwargs)


def run(row: Row, args: Args) -> dict[str, float | str]:
    if args.threads:
        th.set_num_threads(args.threads)
    th.manual_seed(0)
    model = build_model(row, args)
    fill_buffer(model, args.episodes, 250 if args.config == "paper" else CPU_CONFIGS[args.config][1])
    model.set_logger(configure(None, []))
    batch = model.batch_size if args.config in CPU_CONFIGS else 32
    # train(n) runs update_ratio * n updates under gradient_steps=-1 (CoRe's ratio): ask for what gives one block,
    # and count the updates really made by _n_updates.
    per_call = 1 if model.gradient_steps > 0 else 1.0 / model.update_ratio
    block = args.updates if args.config in CPU_CONFIGS else 1
    calls = int(round(block * per_call)) if model.gradient_steps < 0 else block
    for _ in range(args.warmup):
        model.train(gradient_steps=int(round(per_call)), batch_size=batch)
    phase_times: dict[str, list[float]] = {}

    def record_phases(report: UpdateReport) -> None:
        for phase, seconds in report.phase_seconds.items():
            phase_times.setdefault(phase, []).append(seconds)

    model.update_observers.append(record_phases)
    wall, cpu = [], []
    for _ in range(args.blocks if args.config in CPU_CONFIGS else args.updates):
        before = model._n_updates
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        model.train(gradient_steps=calls, batch_size=batch)
        made = model._n_updates - before
        wall.append((time.perf_counter() - start_wall) / made)
        cpu.append((time.process_time() - start_cpu) / made)
    if args.config in CPU_CONFIGS:
        # The fastest block: the least disturbed by other processes.
        result: dict[str, float | str] = {"total": min(wall), "total_min": min(wall), "cpu_s": min(cpu)}
    else:
        result = {"total": statistics.median(wall), "total_min": min(wall), "cpu_s": statistics.median(cpu)}
    model.update_observers.remove(record_phases)
    result.update({phase: statistics.median(times) for phase, times in phase_times.items()})
    result.update(device=str(model.device), precision=model.encoder_precision)
    result["conv_flops"] = conv_flops_per_update(model)
    result["layers"] = conv_layer_profile(model)  # type: ignore[assignment]
    result["passes"] = 2 if model.critic_model_update == "sequential" else 1
    result["peak_rss_gib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return result


def conv_layer_profile(model: CoReSAC, repeats: int = 3) -> list[dict[str, float | str]]:
    """Each encoder convolution alone on one update's crops (``batch_size * sequence_length`` images), in the
    model's layout and precision: forward and backward seconds (the best of ``repeats``) and their FLOPs.

    The backward is the input gradient plus the weight gradient (each a forward's FLOPs); the first layer's input
    needs no gradient, as in the update.
    """
    extractor = model.policy.features_extractor
    encoder = extractor.encoder
    convs = [m for m in encoder.convs if isinstance(m, th.nn.Conv2d)]
    images = model.batch_size * model.sequence_length
    side, channels = extractor.crop_size, convs[0].in_channels
    autocast = (
        th.autocast(device_type=model.device.type, dtype=th.bfloat16)
        if model.encoder_precision == "bf16"
        else contextlib.nullcontext()
    )
    profile: list[dict[str, float | str]] = []
    for index, conv in enumerate(convs):
        x = th.rand(images, channels, side, side, device=model.device).contiguous(memory_format=encoder.memory_format)
        x.requires_grad_(index > 0)
        with autocast:
            out = conv(x)
        forward_flops = 2.0 * out[0].numel() * conv.in_channels * conv.kernel_size[0] * conv.kernel_size[1]
        forward_flops *= images
        grad = th.randn_like(out)

        def forward() -> th.Tensor:
            with autocast:
                return conv(x)

        forward_s = min(_timed(forward) for _ in range(repeats))
        backward_s = min(_timed_backward(forward, grad) for _ in range(repeats))
        backward_flops = forward_flops * (2.0 if index > 0 else 1.0)
        profile.append(
            {
                "layer": f"conv{index} {channels}->{conv.out_channels} s{conv.stride[0]} {side}->{out.shape[-1]}",
                "forward_flops": forward_flops,
                "forward_s": forward_s,
                "backward_flops": backward_flops,
                "backward_s": backward_s,
            }
        )
        conv.zero_grad(set_to_none=True)
        side, channels = out.shape[-1], conv.out_channels
    return profile


def _timed_backward(forward, grad: th.Tensor) -> float:  # type: ignore[no-untyped-def]
    out = forward()
    start = time.perf_counter()
    out.backward(grad)
    return time.perf_counter() - start


def rows(args: Args, device: th.device) -> list[Row]:
    """The configurations to time: the command line's one, or with ``--all`` every row of the docstring."""
    if not args.all:
        layout = "NCHW" if args.nchw else "NHWC"
        return [Row(f"{args.mode}, {args.mixed_precision}, {layout}", args.mode, args.mixed_precision, not args.nchw)]
    table = [Row("default", "sequential", "auto")]
    precisions = ["no", "bf16"] if has_native_bf16(device) else ["no"]
    table += [
        Row(f"{mode} {precision}", mode, precision) for mode in ("sequential", "joint") for precision in precisions
    ]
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
    forward = [
        2.0 * out[2] * out[3] * c.out_channels * c.in_channels * c.kernel_size[0] * c.kernel_size[1]
        for c, out in zip(convs, shapes)
    ]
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
    print(
        f"torch {th.__version__}, {th.get_num_threads()} threads, CPU capability {th.backends.cpu.get_cpu_capability()} "
        f"({features}), {os.cpu_count()} CPUs, device {device}, load average before: {os.getloadavg()[0]:.2f}"
    )
    if device.type == "cuda":
        print(f"GPU: {th.cuda.get_device_name(device)}")
    if args.config == "paper":
        print(
            "32 sequences x 32 steps, 84x84 crops of",
            f"{args.frame_size or 100}x{args.frame_size or 100} frames, paper model sizes\n",
        )
    else:
        print(
            f"coresac-cpu ({CPU_CONFIGS[args.config][0]}): its batch, sequence length, crops and model sizes; s/update and CPU-s "
            f"from the fastest of {args.blocks} blocks of {args.updates} updates, counted by _n_updates\n"
        )
    table = rows(args, device)
    results = [(row, run_in_fresh_process(row, args)) for row in table]
    if args.config == "cpu-door":  # the DCS CPU config's first row, in this script, as the ratio's baseline
        dcs = Args(**{**vars(args), "config": "cpu"})
        dcs_row = Row(f"{table[0].label} (cartpole)", table[0].mode, table[0].mixed_precision, table[0].channels_last)
        dcs_result = run_in_fresh_process(dcs_row, dcs)
    baseline = next((r["total"] for row, r in results if row.label == AUTHORS_SCHEME), None)
    header = (
        f"{'configuration':>22} {'mode':>10} {'layout':>6} {'precision':>9} | {'s/update':>8} {'min':>6} {'CPU-s':>6} | "
        f"{'sample':>6} {'world_model':>11} {'critic':>6} {'actor':>6} | {'RSS GiB':>7} | {'vs authors':>10}"
    )
    print(header)
    print("-" * len(header))
    for row, r in results:
        layout = "NHWC" if row.channels_last else "NCHW"
        ratio = f"{baseline / r['total']:9.2f}x" if baseline else f"{'':>10}"
        print(
            f"{row.label:>22} {row.mode:>10} {layout:>6} {r['precision']:>9} | {r['total']:8.2f} {r['total_min']:6.2f} "
            f"{r['cpu_s']:6.2f} | {r['sample']:6.3f} {r['world_model']:11.2f} {r['critic']:6.2f} {r['actor']:6.2f} | {r['peak_rss_gib']:7.2f} | {ratio}"
        )
    print(
        "\nCPU-s: this process's CPU seconds per update; unlike wall time it barely changes when other processes "
        "share the cores, at least with --threads 1."
    )
    print(
        f"median of {args.updates} updates after {args.warmup} warm-up; RSS: each row's peak resident memory; load average after: "
        f"{os.getloadavg()[0]:.2f} (other processes share the CPU when it exceeds the threads)"
    )
    row, first = results[0]
    print_layers(first)
    layout = "NHWC" if row.channels_last else "NCHW"
    summary = (
        f"{row.label}: {first['total']:.2f} s/update ({first['cpu_s']:.2f} CPU-s; {row.mode}, {first['precision']}, "
        f"{layout}, --config {args.config}) on {device} with CPU capability "
        f"{th.backends.cpu.get_cpu_capability()} ({features}), load average {os.getloadavg()[0]:.2f}"
    )
    if baseline:
        summary += f"; {baseline / first['total']:.2f}x the in-run authors' scheme ({baseline:.2f} s/update)"
    if args.config == "cpu-door":
        summary += (
            f"; {dcs_result['cpu_s'] / first['cpu_s']:.2f}x fewer CPU-s than coresac-cpu's cartpole update "
            f"in the same script ({dcs_result['total']:.2f} s/update, {dcs_result['cpu_s']:.2f} CPU-s, "
            f"{dcs_result['precision']})"
        )
    if device.type == "cpu":
        # The distance to the limit: the convolutions' FLOPs per second against a large matmul in the same threads
        # and precision (the convolutions are most of an update's arithmetic).
        dtype = th.bfloat16 if first["precision"] == "bf16" else th.float32
        matmul = matmul_flops_per_second(dtype)
        conv_s, conv_flops = conv_seconds(first)
        summary += (
            f"; convolutions {conv_flops / 1e9:.1f} GFLOP in {conv_s:.3f} s = {conv_flops / conv_s / 1e9:.1f} "
            f"GFLOP/s = {100 * conv_flops / conv_s / matmul:.0f} % of a 2048^2 "
            f"{str(dtype).removeprefix('torch.')} matmul ({matmul / 1e9:.1f} GFLOP/s, same threads); "
            f"{100 * conv_s / float(first['total']):.0f} % of the update's time"
        )
    print(summary)


def conv_seconds(result: dict) -> tuple[float, float]:  # type: ignore[type-arg]
    """The update's convolution seconds and FLOPs from the per-layer profile: every pass's forward and backward."""
    layers, passes = result["layers"], int(result["passes"])
    seconds = passes * sum(layer["forward_s"] + layer["backward_s"] for layer in layers)
    flops = passes * sum(layer["forward_flops"] + layer["backward_flops"] for layer in layers)
    return seconds, flops


def print_layers(result: dict) -> None:  # type: ignore[type-arg]
    """The first row's convolutions layer by layer, and what of each phase is not convolution."""
    print(f"\nconvolutions of the first row, alone on one update's crops ({result['precision']}):")
    print(f"{'layer':>26} | {'fwd GFLOP':>9} {'ms':>7} {'GFLOP/s':>7} | {'bwd GFLOP':>9} {'ms':>7} {'GFLOP/s':>7}")
    for layer in result["layers"]:
        print(
            f"{layer['layer']:>26} | {layer['forward_flops'] / 1e9:9.2f} {1e3 * layer['forward_s']:7.1f} "
            f"{layer['forward_flops'] / layer['forward_s'] / 1e9:7.1f} | {layer['backward_flops'] / 1e9:9.2f} "
            f"{1e3 * layer['backward_s']:7.1f} {layer['backward_flops'] / layer['backward_s'] / 1e9:7.1f}"
        )
    forward = sum(layer["forward_s"] for layer in result["layers"])
    backward = sum(layer["backward_s"] for layer in result["layers"])
    # Where the conv passes fall: both forwards and the model loss's backward in world_model (sequential), the
    # critic loss's backward through Theta in critic; the joint update's one backward is in critic.
    conv_in = (
        {"world_model": 2 * forward + backward, "critic": backward}
        if result["passes"] == 2
        else {"world_model": forward, "critic": backward}
    )
    parts = []
    for phase in ("sample", "world_model", "critic", "actor"):
        rest = float(result[phase]) - conv_in.get(phase, 0.0)
        parts.append(f"{phase} {rest:.3f}")
    total = sum(float(result[phase]) for phase in ("sample", "world_model", "critic", "actor"))
    print(
        f"non-conv remainder by phase (phase time less its convolutions), s: {', '.join(parts)}; "
        f"sum {total - conv_seconds(result)[0]:.3f} of {total:.3f}\n"
    )


if __name__ == "__main__":
    main()
