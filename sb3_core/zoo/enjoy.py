"""Watch or replay a trained agent with rl_zoo3's ``enjoy``, with ``coresac`` and ``distracting_envs`` available.

    python -m sb3_core.zoo.enjoy --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1 --no-render

Every rl_zoo3 ``enjoy`` option works (``--load-best``, ``--load-checkpoint N``, ``-n``, ``--deterministic``, ...).
Without ``--no-render`` the episode is shown in a window (``render_mode="human"``, which needs pygame, the ``human``
extra, and a display; each missing one is one error line). ``--num-threads`` defaults to 1, right for acting.
"""

from __future__ import annotations

import importlib.util
import os
import sys

from sb3_core.zoo import cli

PROG = "sb3_core.zoo.enjoy"

#: Replay capacity when a model is loaded only to act (rl_zoo3 does this for its own off-policy algorithms).
INFERENCE_BUFFER_SIZE = 64


def _inference_class(cls: type) -> type:
    """``cls`` whose ``load`` defaults to a tiny replay buffer: enjoy never trains, so do not allocate GBs."""

    def load(klass, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        kwargs.setdefault("buffer_size", INFERENCE_BUFFER_SIZE)
        return cls.load.__func__(klass, path, *args, **kwargs)

    return type(cls.__name__, (cls,), {"load": classmethod(load), "__module__": cls.__module__})


def check_can_render(env_id: str) -> None:
    """One error line when ``env_id`` cannot be shown in a window here: no human or rgb_array render mode (Gymnasium
    wraps rgb_array in its pygame ``HumanRendering``), no pygame, or (on Linux) no display."""
    import gymnasium as gym

    creator = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
    modes = list(getattr(creator, "metadata", {}).get("render_modes") or [])
    if not {"human", "rgb_array", "rgb_array_list"} & set(modes):
        cli.fail(PROG, f"{env_id} cannot be shown in a window (render modes {modes}); pass --no-render")
    if importlib.util.find_spec("pygame") is None:
        cli.fail(PROG, "showing the episode needs pygame: pip install -e \".[human]\" (or pass --no-render)")
    headless = not any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"))
    if sys.platform.startswith("linux") and headless:
        cli.fail(
            PROG,
            "showing the episode needs a display and DISPLAY is not set: run under a desktop or xvfb-run, "
            "or pass --no-render (python -m sb3_core.zoo.video writes the episode to a file)",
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
