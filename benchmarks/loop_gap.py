"""Seconds per CoReSAC update inside ``learn`` against a bare ``model.train()`` on the same model, same process.

The CPU configuration (``coresac-cpu``) on a real DCS ID: ``learn`` fills the buffer with the warm-up episodes and
then runs ``--phases`` training phases (one per episode, as CoRe does); each phase's updates are timed from inside
(``update_observers``). Then ``model.train()`` alone runs the same number of updates on the same model and buffer.
A gap between the two is time that the loop adds to the updates themselves.

    python benchmarks/loop_gap.py                      # one torch thread, no progress bar
    python benchmarks/loop_gap.py --progress-bar       # with SB3's progress bar, as train -P shows it
    python benchmarks/loop_gap.py --threads 2
    python benchmarks/loop_gap.py --mixed-precision no     # fp32 (or bf16) instead of what "auto" picks here
    python benchmarks/loop_gap.py --checkpoint RUN/rl_model_7500_steps.zip   # later in a run: a checkpoint of the
                                                                             # CPU config and its replay buffer

The last line: seconds per update in the loop and bare, their ratio, the CPU capability torch reports and the
load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import gymnasium as gym
import torch as th

import distracting_envs  # noqa: F401  (registers the IDs)
from sb3_core import CoReSAC
from sb3_core.precision import MIXED_PRECISION_CHOICES
from sb3_core.update import UpdateReport
from sb3_core.zoo.hyperparams import load_hyperparams, split_hyperparams
from sb3_core.zoo.runs import files_of_model


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="DCS/cartpole-swingup-dynamic-medium-v0")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (1: the README's command)")
    parser.add_argument("--phases", type=int, default=2, help="training phases (episodes) timed inside learn")
    parser.add_argument("--updates-per-phase", type=int, default=16, help="updates per phase (sets update_ratio)")
    parser.add_argument("--progress-bar", action="store_true", help="learn with SB3's progress bar")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--mixed-precision",
        choices=MIXED_PRECISION_CHOICES,
        default="auto",
        help="the encoder's precision (default: auto, as coresac-cpu trains)",
    )
    parser.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="a coresac-cpu checkpoint zip (rl_model_N_steps.zip) to continue, with the replay buffer "
        "saved beside it (rl_model_replay_buffer_N_steps.pkl); default: a new model",
    )
    args = parser.parse_args(argv)

    th.set_num_threads(args.threads)
    model_kwargs, run = split_hyperparams(load_hyperparams(args.env, "coresac", conf_file="coresac-cpu"))
    env = gym.make(args.env, **run["env_kwargs"])
    episode = env.spec.max_episode_steps or 125
    model_kwargs["update_ratio"] = args.updates_per_phase / episode
    model_kwargs["mixed_precision"] = args.mixed_precision
    if args.checkpoint is None:
        model = CoReSAC(env=env, seed=args.seed, device="cpu", **model_kwargs)
    else:
        model = CoReSAC.load(
            args.checkpoint,
            env=env,
            device="cpu",
            update_ratio=model_kwargs["update_ratio"],
            mixed_precision=args.mixed_precision,
        )
        model.load_replay_buffer(replay_buffer_beside(args.checkpoint))

    in_loop: list[float] = []
    last = [0.0]

    def on_update(report: UpdateReport) -> None:
        now = time.perf_counter()
        if report.done > 1:  # the first update of a phase also holds the gap since the phase began
            in_loop.append(now - last[0])
        last[0] = now

    model.update_observers.append(on_update)
    start = time.perf_counter()
    if args.checkpoint is None:
        model.learn(model.learning_starts + args.phases * episode, progress_bar=args.progress_bar)
    else:
        model.learn(args.phases * episode, progress_bar=args.progress_bar, reset_num_timesteps=False)
    learn_s = time.perf_counter() - start

    bare: list[float] = []
    for _ in range(args.phases):
        in_loop_before = len(in_loop)
        last[0] = time.perf_counter()
        model.train(gradient_steps=episode, batch_size=model.batch_size)
        bare.extend(in_loop[in_loop_before:])
        del in_loop[in_loop_before:]
    env.close()

    loop_s, bare_s = statistics.median(in_loop), statistics.median(bare)
    print(
        f"learn: {learn_s:.1f} s for {model.num_timesteps} steps; updates timed in the loop {len(in_loop)}, bare {len(bare)}"
    )
    print(
        f"s/update: in learn {loop_s:.3f} (median), bare train() {bare_s:.3f}, ratio {loop_s / bare_s:.2f}; "
        f"threads {args.threads}, progress bar {args.progress_bar}; CPU {th.backends.cpu.get_cpu_capability()}, "
        f"encoder precision {model.encoder_precision}; load average {os.getloadavg()[0]:.2f}"
    )


def replay_buffer_beside(checkpoint: Path) -> Path:
    """The replay buffer that the checkpoint callback saved with ``rl_model_N_steps.zip``."""
    buffer = files_of_model(checkpoint)["replay_buffer"]
    if not buffer.is_file():
        raise SystemExit(f"--checkpoint {checkpoint}: its replay buffer {buffer.name} is not beside it")
    return buffer


if __name__ == "__main__":
    main()
