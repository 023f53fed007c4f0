"""Train with rl_zoo3, with ``coresac`` added and this project's configs and protocol as defaults.

    python -m sb3_core.train --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 --seed 0 -f logs
    python -m sb3_core.train --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs \\
        -i logs/coresac/DCS-cheetah-run-dynamic-medium-v0_1            # resume from the newest checkpoint
    python -m sb3_core.train --algo sac --env DCS/cartpole-swingup-clean-v0   # the SB3 SAC baseline

Every rl_zoo3 option works (``-n``, ``--eval-freq``, ``--eval-episodes``, ``--save-freq``, ``--save-replay-buffer``,
``-tb``, ``-P``, ``--env-kwargs``, ``--eval-env-kwargs``, ``-params``, ``-optimize``, ...). What this wrapper adds:

* ``-conf`` defaults to the packaged ``zoo_configs/{algo}.yml``; ``-conf coresac-cpu`` names a packaged file;
* ``distracting_envs`` is imported, so ``DCS/*`` and ``Robosuite/*`` IDs are registered;
* ``-i`` also takes a run folder (its newest checkpoint);
* the protocol of :mod:`sb3_core.zoo_experiment` (validation-split evaluation, CSV and timing logs, resumable
  checkpoints, checks that fail with one line).
"""

from __future__ import annotations

import sys

from sb3_core import zoo
from sb3_core.hyperparams import ConfigError, config_dir, resolve_conf_file
from sb3_core.zoo_checkpoint import latest_checkpoint

PROG = "sb3_core.train"


def prepare_argv(argv: list[str]) -> tuple[list[str], frozenset[str]]:
    """Check the algorithm and env ID, fill in the default ``-conf`` and resolve ``-i RUN_FOLDER``.

    :param argv: the command line without the program name.
    :return: the command line for rl_zoo3, and the protocol flags given explicitly.
    """
    import os

    args = zoo.pre_parse(argv)
    if args.help:
        return argv, frozenset()
    zoo.check_algo(PROG, args.algo)
    zoo.check_env_id(PROG, args.env, args.gym_packages)
    if args.conf_file is not None or (config_dir() / f"{args.algo}.yml").is_file():
        # Our packaged config by default; any other algorithm keeps rl_zoo3's own default file.
        try:
            conf = resolve_conf_file(args.conf_file, args.algo)
        except ConfigError as e:
            zoo.fail(PROG, str(e))
        argv = zoo.replace_option(argv, ("-conf", "--conf-file"), conf)
    if args.trained_agent and os.path.isdir(args.trained_agent):
        checkpoint = latest_checkpoint(args.trained_agent)
        if checkpoint is None:
            zoo.fail(PROG, f"no checkpoint (rl_model_*_steps.zip) in {args.trained_agent}")
        argv = zoo.replace_option(argv, ("-i", "--trained-agent"), str(checkpoint))
    elif args.trained_agent and not (args.trained_agent.endswith(".zip") and os.path.isfile(args.trained_agent)):
        zoo.fail(PROG, f"-i {args.trained_agent}: not a model .zip file or a run folder")
    explicit = frozenset(k for k in ("eval_freq", "eval_episodes", "save_freq") if getattr(args, k) is not None)
    return argv, explicit


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-train``)."""
    import rl_zoo3.train

    from sb3_core.zoo_experiment import CoreExperimentManager

    argv = list(sys.argv[1:] if argv is None else argv)
    zoo.register_algorithms()
    argv, CoreExperimentManager.explicit_cli = prepare_argv(argv)
    rl_zoo3.train.ExperimentManager = CoreExperimentManager  # type: ignore[misc]
    saved_argv, sys.argv = sys.argv, [PROG, *argv]
    try:
        rl_zoo3.train.train()
    except ConfigError as e:
        zoo.fail(PROG, str(e))
    finally:
        sys.argv = saved_argv


if __name__ == "__main__":
    main()
