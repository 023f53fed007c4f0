"""Command line: ``python -m distracting_envs {list, preview, check-davis}``.

``list`` prints every registered ID; ``preview ID --out FILE.gif|FILE.png`` writes a short random-action rollout as a
GIF or a PNG strip; ``check-davis PATH`` reports which DAVIS 2017 train/validation videos a folder has.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import numpy as np

#: ``--help``'s description: plain text, since argparse prints it as is (the module docstring is reST).
DESCRIPTION = (
    "The Distracting Control Suite (DCS/...) and Robosuite door (Robosuite/...) environments: list every ID, "
    "preview one as a GIF or PNG strip, or check a DAVIS 2017 folder."
)


def _list(_: argparse.Namespace) -> int:
    from distracting_envs import list_ids

    print("\n".join(list_ids()))
    return 0


def _parse_env_kwargs(pairs: Sequence[str]) -> dict:
    kwargs = {}
    for pair in pairs:
        if "=" not in pair:
            raise SystemExit(f"error: --env-kwargs expects key=value pairs, got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            kwargs[key] = json.loads(value)
        except json.JSONDecodeError:
            kwargs[key] = value  # a bare string, e.g. split=validation
    return kwargs


def _preview(args: argparse.Namespace) -> int:
    import cv2
    import gymnasium as gym
    from tqdm import tqdm

    import distracting_envs

    if args.id not in gym.registry:
        import difflib

        close = difflib.get_close_matches(args.id, distracting_envs.list_ids(), n=5, cutoff=0.6)
        hint = f" Similar: {', '.join(close)}." if close else ""
        print(
            f"error: unknown environment ID {args.id!r} (see `python -m distracting_envs list`).{hint}", file=sys.stderr
        )
        return 2
    if not args.out.lower().endswith((".gif", ".png")):
        print(f"error: --out must end in .gif or .png, got {args.out!r}", file=sys.stderr)
        return 2
    try:
        env = gym.make(args.id, **_parse_env_kwargs(args.env_kwargs))
    except (TypeError, ValueError) as error:  # a misspelled or out-of-range kwarg: the constructor's one line
        print(f"error: {str(error).split(' was raised from the environment creator')[0]}", file=sys.stderr)
        return 2
    space = env.action_space
    if not isinstance(space, gym.spaces.Box):  # every ID of this package acts in a Box; another registry's may not
        env.close()
        print(f"error: preview draws uniform actions from a Box action space; {args.id} has {space}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(args.seed)
    obs, _ = env.reset(seed=args.seed)
    if args.id.startswith("Robosuite/"):
        # Otherwise the bar sits at 0 with no word: robosuite's controllers are numba functions, compiled on the
        # first step (13 s on a 2-core EPYC at load 2.8, 31 s on a 2-core AVX2 VM at load 7-10) and cached after.
        print(
            "preview: the first step compiles robosuite's controllers (numba; up to about 30 s on a 2-core CPU, "
            "cached for later runs)",
            file=sys.stderr,
        )
    frames = [obs]
    for _ in tqdm(range(args.steps - 1), desc=f"preview {args.id}", unit="step", disable=args.steps < 20):
        action = rng.uniform(space.low, space.high).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(obs["image"] if isinstance(obs, dict) else obs)
        if terminated or truncated:
            break
    env.close()
    frames = [f["image"] if isinstance(f, dict) else f for f in frames]
    if args.out.lower().endswith(".gif"):
        import imageio.v2 as imageio

        # imageio's GIF writer (pillow) takes the per-frame duration in milliseconds.
        imageio.mimsave(args.out, frames, duration=1000.0 / env.metadata.get("render_fps", 25), loop=0)
    else:
        picked = [frames[i] for i in np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)]
        cv2.imwrite(args.out, cv2.cvtColor(np.concatenate(picked, axis=1), cv2.COLOR_RGB2BGR))
    print(f"wrote {args.out} ({len(frames)} frames of {frames[0].shape[1]}x{frames[0].shape[0]})")
    return 0


def _check_davis(args: argparse.Namespace) -> int:
    from distracting_envs.dcs.davis_layout import check_davis

    try:
        report = check_davis(args.path)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(report.format())
    return 0 if report.complete else 1


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m distracting_envs", description=DESCRIPTION)
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="print every registered ID").set_defaults(run=_list)
    preview = commands.add_parser("preview", help="write a short random-action rollout as a GIF or PNG strip")
    preview.add_argument("id", help="environment ID, e.g. DCS/cheetah-run-dynamic-medium-v0")
    preview.add_argument("--out", required=True, help="output file ending in .gif or .png")
    preview.add_argument("--steps", type=int, default=50, help="agent steps to record (default 50)")
    preview.add_argument("--seed", type=int, default=0)
    preview.add_argument(
        "--env-kwargs",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help='constructor kwargs, values in JSON (e.g. height=84 render_quality="fast")',
    )
    preview.set_defaults(run=_preview)
    davis = commands.add_parser("check-davis", help="check a DAVIS 2017 JPEGImages/480p folder")
    davis.add_argument("path")
    davis.set_defaults(run=_check_davis)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
