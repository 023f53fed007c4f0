"""Agent steps per second of DCS environments, optionally side by side with the PyPI ``distracting-control``.

Each configuration runs in a fresh process (its own GL context), with warm-up steps before the timed ones and random
uniform actions. The reference is PyPI ``distracting-control`` 0.1.1rc3 driven the way the CoRe code drives it: frame
skip = action repeat, with the suite's pixel wrapper rendering at every physics step (240×320, the dm_control
default), then a resize to the observation. Both sides read the same DAVIS-layout folder (a synthetic one written
here unless ``--davis`` is given), so neither pays a different decode cost.

The reference needs the old ``gym`` package, so install it in a separate environment and pass its interpreter::

    python -m venv --system-site-packages /tmp/refenv
    /tmp/refenv/bin/pip install --no-deps distracting-control==0.1.1rc3 gym==0.26.2 gym-notices
    python benchmarks/env_throughput.py --reference-python /tmp/refenv/bin/python --fidelity

``--fidelity`` also reports the mean absolute pixel difference of the default (auto-sized) skybox texture against the
suite's 800×800 upload, on the observation and on the full render, over one seeded episode start.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

DEFAULT_IDS = ["DCS/cheetah-run-dynamic-medium-v0"]


def _ours(env_id: str, steps: int, warmup: int, env_kwargs: dict) -> dict:
    import gymnasium as gym

    import distracting_envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **env_kwargs)
    start = time.perf_counter()
    env.reset(seed=0)
    reset_s = time.perf_counter() - start
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    for _ in range(warmup):
        env.step(rng.uniform(low, high).astype(np.float32))
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(np.float32))
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    start = time.perf_counter()
    env.reset()
    second_reset_s = time.perf_counter() - start
    unwrapped = env.unwrapped
    env.close()
    return {
        "agent_steps_per_s": steps / elapsed,
        "ms_per_agent_step": 1000 * elapsed / steps,
        "first_reset_s": reset_s,
        "reset_s": second_reset_s,
        "action_repeat": unwrapped.action_repeat,
        "texture": getattr(unwrapped, "background_texture_size", None),
    }


def _reference(
    domain: str,
    task: str,
    difficulty: str,
    dynamic: bool,
    action_repeat: int,
    steps: int,
    warmup: int,
    davis: str,
    height: int,
    width: int,
) -> dict:
    import cv2
    import mujoco

    # mujoco >= 3 renamed tex_rgb to tex_data; every DCS code base still reads tex_rgb.
    mujoco.MjModel.tex_rgb = property(lambda self: self.tex_data)
    from distracting_control import suite as dcs_suite

    env = dcs_suite.load(
        domain,
        task,
        difficulty=difficulty,
        dynamic=dynamic,
        distraction_types=("background", "camera", "color"),
        background_dataset_path=davis,
        background_dataset_videos="train",
        distraction_seed=0,
    )

    def agent_step(action):
        reward = 0.0
        for _ in range(action_repeat):
            time_step = env.step(action)
            reward += time_step.reward or 0.0
        cv2.resize(time_step.observation["pixels"], (width, height), interpolation=cv2.INTER_AREA)
        return time_step

    start = time.perf_counter()
    env.reset()
    reset_s = time.perf_counter() - start
    spec = env.action_spec()
    rng = np.random.default_rng(0)
    for _ in range(warmup):
        agent_step(rng.uniform(spec.minimum, spec.maximum))
    start = time.perf_counter()
    for _ in range(steps):
        if agent_step(rng.uniform(spec.minimum, spec.maximum)).last():
            env.reset()
    elapsed = time.perf_counter() - start
    start = time.perf_counter()
    env.reset()
    return {
        "agent_steps_per_s": steps / elapsed,
        "ms_per_agent_step": 1000 * elapsed / steps,
        "first_reset_s": reset_s,
        "reset_s": time.perf_counter() - start,
        "action_repeat": action_repeat,
    }


def _fidelity(env_id: str, davis: str, steps: int) -> dict:
    import gymnasium as gym

    import distracting_envs  # noqa: F401

    def rollout(**kwargs):
        env = gym.make(env_id, background_dataset_path=davis, **kwargs)
        observations, renders = [env.reset(seed=1)[0]], [env.unwrapped._frame.copy()]
        rng = np.random.default_rng(0)
        for _ in range(steps):
            observations.append(env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))[0])
            renders.append(env.unwrapped._frame.copy())
        size = env.unwrapped.background_texture_size
        env.close()
        return np.array(observations, dtype=np.float64), np.array(renders, dtype=np.float64), size

    obs_800, render_800, _ = rollout(background_texture_size=800)
    obs_auto, render_auto, size = rollout()
    return {
        "texture": size,
        "obs_mean_abs_diff": float(np.abs(obs_auto - obs_800).mean()),
        "render_mean_abs_diff": float(np.abs(render_auto - render_800).mean()),
    }


def _run_worker(kind: str, payload: dict, python: str = sys.executable) -> dict:
    """Run one measurement in a fresh process and return its JSON result."""
    cmd = [python, os.path.abspath(__file__), "--worker", kind, json.dumps(payload)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} worker failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ids", nargs="+", default=DEFAULT_IDS)
    parser.add_argument("--steps", type=int, default=200, help="timed agent steps per configuration")
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--modes", nargs="+", default=["default", "fast"], choices=["default", "fast"])
    parser.add_argument("--davis", default=None, help="DAVIS-layout folder (default: a synthetic one)")
    parser.add_argument("--reference-python", default=None, help="interpreter with distracting-control installed")
    parser.add_argument("--fidelity", action="store_true", help="also measure the texture-size pixel difference")
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()

    if args.worker:
        kind, payload = args.worker[0], json.loads(args.worker[1])
        result = {"ours": _ours, "reference": _reference, "fidelity": _fidelity}[kind](**payload)
        print(json.dumps(result))
        return

    from distracting_envs.dcs.davis_layout import write_synthetic_davis
    from distracting_envs.dcs.videos import TRAIN_VIDEOS
    from distracting_envs.registry import dcs_envs

    davis = args.davis
    if davis is None:
        davis = os.path.join(tempfile.gettempdir(), "distracting_envs_bench_davis")
        if not os.path.isdir(davis):
            print(f"writing a synthetic DAVIS-layout folder (8 train videos x 60 frames, 854x480) to {davis}")
            write_synthetic_davis(davis, TRAIN_VIDEOS[:8], num_frames=60)
    kwargs_by_id = {e.id: e.kwargs for e in dcs_envs()}
    print(
        f"machine: {os.cpu_count()} CPUs, MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl (default)')}, "
        f"load average before: {os.getloadavg()[0]:.2f}"
    )
    print(f"{args.steps} timed agent steps after {args.warmup} warm-up steps, random actions, fresh process each")
    print(f"{'config':58s} {'agent steps/s':>13s} {'ms/step':>8s} {'reset s':>8s}")
    for env_id in args.ids:
        if env_id not in kwargs_by_id:
            raise SystemExit(f"unknown DCS ID {env_id!r}")
        results = {}
        if args.reference_python:
            kw = kwargs_by_id[env_id]
            from distracting_envs.dcs.tasks import default_action_repeat

            results["reference"] = _run_worker(
                "reference",
                {
                    "domain": kw["domain"],
                    "task": kw["task"],
                    "difficulty": kw.get("difficulty"),
                    "dynamic": kw.get("dynamic", False),
                    "action_repeat": default_action_repeat(kw["domain"], kw["task"]),
                    "steps": max(20, args.steps // 4),
                    "warmup": 2,
                    "davis": davis,
                    "height": 100,
                    "width": 100,
                },
                python=args.reference_python,
            )
            label = f"{env_id} reference (PyPI DCS, render every physics step)"
            r = results["reference"]
            print(f"{label:58s} {r['agent_steps_per_s']:13.2f} {r['ms_per_agent_step']:8.1f} {r['reset_s']:8.3f}")
        for mode in args.modes:
            env_kwargs = {"render_quality": mode}
            if "background" in kwargs_by_id[env_id].get("distractions", ()):
                env_kwargs["background_dataset_path"] = davis
            r = results[mode] = _run_worker(
                "ours", {"env_id": env_id, "steps": args.steps, "warmup": args.warmup, "env_kwargs": env_kwargs}
            )
            label = f"{env_id} {mode} (texture {r['texture']})"
            ratio = ""
            if "reference" in results:
                ratio = f"  {r['agent_steps_per_s'] / results['reference']['agent_steps_per_s']:.1f}x reference"
            print(
                f"{label:58s} {r['agent_steps_per_s']:13.2f} {r['ms_per_agent_step']:8.1f} {r['reset_s']:8.3f}{ratio}"
            )
        if args.fidelity and "background" in kwargs_by_id[env_id].get("distractions", ()):
            f = _run_worker("fidelity", {"env_id": env_id, "davis": davis, "steps": 20})
            print(
                f"{env_id}: texture {f['texture']} vs 800x800 upload, mean |diff| "
                f"observation {f['obs_mean_abs_diff']:.3f}, render {f['render_mean_abs_diff']:.3f} (of 255)"
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
