"""Watch or replay a trained agent with rl_zoo3's ``enjoy``, with ``coresac`` and ``distracting_envs`` available.

    python -m sb3_core.zoo.enjoy --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1 --no-render

Every rl_zoo3 ``enjoy`` option works (``--load-best``, ``--load-checkpoint N``, ``-n``, ``--deterministic``, ...).
Without ``--no-render`` the episode is shown in a window (``render_mode="human"``, which needs pygame, the ``human``
extra, and a display; each missing one is one error line), each frame enlarged to at least 480 px a side (see
:mod:`distracting_envs.human`). A log folder without the run, or a run without the model, is one error line that
says what is there and how to train one. ``--num-threads`` defaults to 1, right for acting.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from sb3_core.zoo import cli
from sb3_core.zoo.runs import BEST_MODEL

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

PROG = "sb3_core.zoo.enjoy"

#: Replay capacity when a model is loaded only to act (rl_zoo3 does this for its own off-policy algorithms).
INFERENCE_BUFFER_SIZE = 64
#: rl_zoo3's ``-f`` default, for which its ``enjoy`` downloads missing models from the Hugging Face hub.
HUB_FOLDER = "rl-trained-agents"


def _inference_class(cls: type[BaseAlgorithm]) -> type[BaseAlgorithm]:
    """``cls`` whose ``load`` defaults to a tiny replay buffer (enjoy never trains, so do not allocate GBs) and
    unpickles nothing of the zip (:func:`sb3_core.save_util.safe_custom_objects`: it may be someone else's)."""

    def load(klass, path, *args, **kwargs):
        from sb3_core.model_file import ModelFileError
        from sb3_core.save_util import safe_custom_objects

        kwargs.setdefault("buffer_size", INFERENCE_BUFFER_SIZE)
        try:
            safe = safe_custom_objects(path, cls)
        except ModelFileError as e:
            cli.fail(PROG, str(e))
        # rl_zoo3's own stand-ins (learning rate 0 and so on) win: enjoy does not train.
        kwargs["custom_objects"] = {**safe, **(kwargs.get("custom_objects") or {})}
        # The classmethod's function, called with the subclass, so that SB3 builds the subclass (mypy types a
        # classmethod bound to its class as a plain callable).
        return cls.load.__func__(klass, path, *args, **kwargs)  # type: ignore[attr-defined]

    return type(cls.__name__, (cls,), {"load": classmethod(load), "__module__": cls.__module__})


def check_run_files(folder: str, algo: str, env_id: str, packages: list[str] | None = None) -> None:
    """One error line when a run's ``config.yml`` or ``args.yml`` holds more than data: rl_zoo3's ``enjoy`` reads
    them with yaml's full loader, which would run the code a tag names. Files that pass
    :func:`sb3_core.zoo.safe_files.load_yaml` hold only plain values and OrderedDicts, so that read is harmless.
    The ``env_wrapper`` and ``vec_env_wrapper`` a ``config.yml`` names, which rl_zoo3 imports and calls, must be
    wrapper classes of an allowed package (:mod:`sb3_core.zoo.named_classes`).

    :param folder: ``-f``, the log folder; ``algo``, ``env_id``: the run's, naming its folders.
    :param packages: the ``--gym-packages`` given: a config may name their classes too.
    """
    from sb3_core.zoo.named_classes import NamedClassError, check_named_classes
    from sb3_core.zoo.runs import env_name
    from sb3_core.zoo.safe_files import UnsafeFileError, load_yaml

    name = env_name(env_id)
    for path in sorted(Path(folder, algo).glob(f"{name}_*/{name}/*.yml")):
        try:
            data = load_yaml(path)
            if path.name == "config.yml" and isinstance(data, dict):
                check_named_classes(data, str(path), packages or ())
        except (UnsafeFileError, NamedClassError) as e:
            cli.fail(PROG, str(e))
        except Exception:  # unreadable or not YAML: rl_zoo3 says so itself
            continue


def check_can_render(env_id: str) -> None:
    """One error line when ``env_id`` cannot be shown in a window here: no human or rgb_array render mode (Gymnasium
    wraps rgb_array in its pygame ``HumanRendering``), no pygame, or (on Linux) no display.

    The render modes are the entry point's ``metadata`` (this project's ``make_*`` functions carry their class's,
    with ``"human"``); an entry point without one is left to ``gym.make``, as it is for Gymnasium."""
    import gymnasium as gym

    spec = gym.spec(env_id)
    entry_point = spec.entry_point
    creator = gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
    metadata = getattr(creator, "metadata", None)
    if isinstance(metadata, dict):
        modes = list(metadata.get("render_modes") or [])
        if not {"human", "rgb_array", "rgb_array_list"} & set(modes):
            cli.fail(PROG, f"{env_id} cannot be shown in a window (render modes {modes}); pass --no-render")
    if importlib.util.find_spec("pygame") is None:
        cli.fail(PROG, 'showing the episode needs pygame: pip install -e ".[human]" (or pass --no-render)')
    headless = not any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"))
    if sys.platform.startswith("linux") and headless:
        cli.fail(
            PROG,
            "showing the episode needs a display and DISPLAY is not set: run under a desktop or xvfb-run, "
            "or pass --no-render (python -m sb3_core.zoo.video writes the episode to a file)",
        )


def _run_options(argv: list[str]) -> argparse.Namespace:
    """The options that pick the model, with rl_zoo3's defaults (unparsable values are left for rl_zoo3)."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("-f", "--folder", default=HUB_FOLDER)
    parser.add_argument("--exp-id", default="0")
    parser.add_argument("--load-best", action="store_true")
    parser.add_argument("--load-checkpoint", default=None)
    parser.add_argument("--load-last-checkpoint", action="store_true")
    args, _ = parser.parse_known_args(argv)
    return args


def _runs(algo_folder: Path) -> list[str]:
    """The run folders (``{EnvName}_{k}``) directly in ``algo_folder``, in name order."""
    if not algo_folder.is_dir():
        return []
    return sorted(p.name for p in algo_folder.iterdir() if p.is_dir() and re.fullmatch(r".+_\d+", p.name))


def check_run(
    folder: str,
    algo: str,
    env_id: str,
    exp_id: int,
    load_best: bool = False,
    load_checkpoint: str | None = None,
    load_last_checkpoint: bool = False,
) -> None:
    """One error line when rl_zoo3's ``enjoy`` would find no run or no model for these options (it asserts, or raises a
    traceback): which folder and file it looks for, which runs or models are there, and how to get one.

    :param folder: ``-f``, the log folder.
    :param algo: ``--algo``.
    :param env_id: ``--env``.
    :param exp_id: ``--exp-id`` (0: the newest run, -1: no run folder).
    :param load_best: ``--load-best``.
    :param load_checkpoint: ``--load-checkpoint``.
    :param load_last_checkpoint: ``--load-last-checkpoint``.
    """
    from rl_zoo3.utils import EnvironmentName  # rl_zoo3's folder naming (``/`` -> ``-``)

    name = str(EnvironmentName(env_id))
    algo_folder = Path(folder) / algo
    runs = _runs(algo_folder)
    train = f"python -m sb3_core.zoo.train --algo {algo} --env {env_id} -f {folder}"
    if exp_id == -1:
        run = algo_folder
    else:
        if exp_id == 0:
            ids = [int(r.rsplit("_", 1)[1]) for r in runs if r.rsplit("_", 1)[0] == name]
            exp_id = max(ids, default=0)
        run = algo_folder / f"{name}_{exp_id}"
    if not run.is_dir():
        there = (
            "the folder does not exist"
            if not algo_folder.is_dir()
            else f"runs there: {', '.join(runs)}"
            if runs
            else "it holds no runs"
        )
        wanted = f"run {name}_{exp_id}" if exp_id > 0 else f"run of {algo} on {env_id}"
        cli.fail(
            PROG,
            f"no {wanted} in {algo_folder} ({there}); enjoy loads {algo_folder}/{name}_N/{name}.zip, "
            f"which `{train}` writes (pass --exp-id N for run N, by default the newest)",
        )
    if load_best:
        model = run / BEST_MODEL
    elif load_checkpoint is not None:
        model = run / f"rl_model_{load_checkpoint}_steps.zip"
    elif load_last_checkpoint:
        if any(run.glob("rl_model_*_steps.zip")):
            return
        model = run / "rl_model_N_steps.zip"
    else:
        model = run / f"{name}.zip"
    if not model.is_file():
        zips = sorted(p.name for p in run.glob("*.zip"))
        there = f"models there: {', '.join(zips)}" if zips else "it holds no model"
        cli.fail(
            PROG,
            f"no model {model} ({there}); the final model is saved when training ends, best_model.zip "
            "(--load-best) at evaluations, rl_model_N_steps.zip (--load-checkpoint N, --load-last-checkpoint) at "
            "checkpoints",
        )


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-enjoy``)."""
    import rl_zoo3
    import rl_zoo3.enjoy

    argv = list(sys.argv[1:] if argv is None else argv)
    for name, cls in cli.register_algorithms().items():
        rl_zoo3.ALGOS[name] = _inference_class(cls)
    args = cli.pre_parse(argv)
    if not args.help:
        cli.check_algo(PROG, args.algo)
        cli.check_env_id(PROG, args.env, args.gym_packages)
        run = _run_options(argv)
        if args.env is not None and HUB_FOLDER not in run.folder and re.fullmatch(r"-?\d+", run.exp_id):
            check_run(
                run.folder,
                args.algo,
                args.env,
                int(run.exp_id),
                run.load_best,
                run.load_checkpoint,
                run.load_last_checkpoint,
            )
        if args.env is not None:
            check_run_files(run.folder, args.algo, args.env, args.gym_packages)
        if not args.no_render:
            check_can_render(args.env)
        if args.num_threads is None:
            # rl_zoo3's default is torch's (one thread per core); acting one observation at a time wants one.
            argv = [*argv, "--num-threads", str(cli.ACTING_THREADS)]
    saved_argv, sys.argv = sys.argv, [PROG, *argv]
    try:
        rl_zoo3.enjoy.enjoy()
    finally:
        sys.argv = saved_argv


if __name__ == "__main__":
    main()
