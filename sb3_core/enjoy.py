"""Watch or replay a trained agent with rl_zoo3's ``enjoy``, with ``coresac`` and ``distracting_envs`` available.

    python -m sb3_core.enjoy --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1 --no-render

Every rl_zoo3 ``enjoy`` option works (``--load-best``, ``--load-checkpoint N``, ``-n``, ``--deterministic``, ...).
"""

from __future__ import annotations

import sys

from sb3_core import zoo

PROG = "sb3_core.enjoy"

#: Replay capacity when a model is loaded only to act (rl_zoo3 does this for its own off-policy algorithms).
INFERENCE_BUFFER_SIZE = 64


def _inference_class(cls: type) -> type:
    """``cls`` whose ``load`` defaults to a tiny replay buffer: enjoy never trains, so do not allocate GBs."""

    def load(klass, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        kwargs.setdefault("buffer_size", INFERENCE_BUFFER_SIZE)
        return cls.load.__func__(klass, path, *args, **kwargs)

    return type(cls.__name__, (cls,), {"load": classmethod(load), "__module__": cls.__module__})


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-enjoy``)."""
    import rl_zoo3
    import rl_zoo3.enjoy

    argv = list(sys.argv[1:] if argv is None else argv)
    for name, cls in zoo.register_algorithms().items():
        rl_zoo3.ALGOS[name] = _inference_class(cls)
    args = zoo.pre_parse(argv)
    if not args.help:
        zoo.check_algo(PROG, args.algo)
        zoo.check_env_id(PROG, args.env, args.gym_packages)
    saved_argv, sys.argv = sys.argv, [PROG, *argv]
    try:
        rl_zoo3.enjoy.enjoy()
    finally:
        sys.argv = saved_argv


if __name__ == "__main__":
    main()
