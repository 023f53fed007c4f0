"""Train with rl_zoo3, with ``coresac`` added and this project's configs and protocol as defaults.

    python -m sb3_core.zoo.train --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 --seed 0 -f logs
    python -m sb3_core.zoo.train --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs \\
        -i logs/coresac/DCS-cheetah-run-dynamic-medium-v0_1            # resume from the newest checkpoint
    python -m sb3_core.zoo.train --algo sac --env DCS/cartpole-swingup-clean-v0   # the SB3 SAC baseline

Every rl_zoo3 option works (``-n``, ``--eval-freq``, ``--eval-episodes``, ``--save-freq``, ``--save-replay-buffer``,
``-tb``, ``-P``, ``--env-kwargs``, ``--eval-env-kwargs``, ``-params``, ``-optimize``, ...). What this wrapper adds:

* ``-conf`` defaults to the packaged ``zoo_configs/{algo}.yml``; ``-conf coresac-cpu`` names a packaged file;
* ``distracting_envs`` is imported, so ``DCS/*`` and ``Robosuite/*`` IDs are registered;
* ``-i`` also takes a run folder (its newest resumable state: a checkpoint, or the final model); without ``-conf``
  the resumed run's own ``config.yml`` is the config, so a run made with ``-conf coresac-cpu`` resumes as it was;
  without ``--seed`` the run's own seed (its ``args.yml``), so a continuation is the same seed, not a new one;
* ``--num-threads`` defaults to 1 (rl_zoo3: torch's default), right for collecting on a shared CPU;
* ``--update-threads-file FILE``: the updates run with the number of torch threads the file holds, read before
  each training phase (the sweep writes it to give a grid's last cells the idle cores); acting keeps
  ``--num-threads``;
* ``-params`` values are checked like the YAML ones, and a value Python cannot read is one error line;
* a start that fails or is interrupted before its first episode leaves no empty run folder behind;
* SIGTERM (``timeout``, ``docker stop``, Slurm or Ray preemption) is handled as Ctrl-C: a resumable checkpoint and
  the ``Resume with:`` line, then exit status 143 (Ctrl-C: 130);
* the protocol of :mod:`sb3_core.zoo.experiment` (validation-split evaluation, CSV and timing logs, resumable
  checkpoints, also on Ctrl-C, checks that fail with one line).
"""

from __future__ import annotations

import contextlib
import errno
import inspect
import os
import shutil
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from sb3_core.errors import TrainingDivergedError
from sb3_core.zoo import cli
from sb3_core.zoo.checkpoint import is_complete, newest_complete_state, newest_state
from sb3_core.zoo.config_files import ConfigError, config_dir, resolve_conf_file
from sb3_core.zoo.runs import (
    CHECKPOINT_PREFIX,
    checkpoint_step,
    continued_run,
    files_of_model,
    final_model,
    is_empty_run,
    newest_continuation,
    read_settings,
    settings_file,
)
from sb3_core.zoo.safe_files import UnsafeFileError, parse_key_values

PROG = "sb3_core.zoo.train"
#: How the messages name a run folder's checkpoints.
CHECKPOINT_GLOB = f"{CHECKPOINT_PREFIX}_*_steps.zip"


def prepare_argv(argv: list[str]) -> tuple[list[str], frozenset[str], str | None]:
    """Check the algorithm, env ID and ``-params``, fill in the default ``-conf`` and resolve ``-i RUN_FOLDER``.

    :param argv: the command line without the program name.
    :return: the command line for rl_zoo3, the protocol flags given explicitly, and the resumed run's
        ``config.yml`` when it serves as the config (``-i`` without ``-conf``).
    """
    args = cli.pre_parse(argv)
    if args.help:
        return argv, frozenset(), None
    cli.check_algo(PROG, args.algo)
    cli.check_env_id(PROG, args.env, args.gym_packages)
    if args.n_timesteps is not None:
        check_n_timesteps(args.n_timesteps)
    for names in DICT_OPTIONS.values():
        check_params(cli.option_values(argv, names), names[0])
    run_config = None
    if args.trained_agent:
        trained_agent, run_config = resolve_trained_agent(args.trained_agent, args.env, args.conf_file is None)
        argv = cli.replace_option(argv, ("-i", "--trained-agent"), trained_agent)
        seed = _seed_given(argv)
        argv = keep_run_seed(argv, seed, settings_file(Path(trained_agent).parent, args.env or "", "args.yml"))
    if run_config is not None:
        argv = cli.replace_option(argv, ("-conf", "--conf-file"), run_config)
    elif args.conf_file is not None or (config_dir() / f"{args.algo}.yml").is_file():
        # Our packaged config by default; any other algorithm keeps rl_zoo3's own default file.
        try:
            conf = resolve_conf_file(args.conf_file, args.algo)
        except ConfigError as e:
            cli.fail(PROG, str(e))
        argv = cli.replace_option(argv, ("-conf", "--conf-file"), conf)
    if args.num_threads is None:
        # rl_zoo3's default is torch's (a thread per core). Collecting acts on one observation at a time, where a
        # second thread only waits on a busy core (20x slower measured on a loaded 2-core machine); updates on an
        # idle machine can take more with --num-threads 2 (or -1).
        argv = [*argv, "--num-threads", str(cli.ACTING_THREADS)]
    explicit = frozenset(k for k in ("eval_freq", "eval_episodes", "save_freq") if getattr(args, k) is not None)
    return argv, explicit, run_config


def check_n_timesteps(value: str) -> int:
    """One error line unless ``-n`` is a positive whole number of agent steps (rl_zoo3 trained on with ``-n 0`` or
    ``-n -5``: ``-1``, its "not given", and any other number below 1 fell back to the config's ``n_timesteps``).

    :param value: the ``-n``/``--n-timesteps`` word.
    :return: the step count.
    """
    try:
        steps = int(value)
    except ValueError:
        steps = 0
    if steps < 1:
        cli.fail(
            PROG, f"-n {value}: expected a positive whole number of agent steps to train (a total, e.g. -n 100000)"
        )
    return steps


def resolve_trained_agent(trained_agent: str, env_id: str | None, use_run_config: bool) -> tuple[str, str | None]:
    """The model zip ``-i`` resumes from, and the run's ``config.yml`` to use as the config.

    :param trained_agent: the ``-i`` value: a run folder, a checkpoint zip or a final model zip.
    :param env_id: the ``--env`` ID (names the run's parameter folder).
    :param use_run_config: whether the run's own config should be returned (no ``-conf`` was given).
    :return: the zip path, and the config path (``None`` when not wanted or the run has none).
    """
    note = None
    if os.path.isdir(trained_agent):
        run = Path(trained_agent)
        newest = newest_state(run, env_id)
        if newest is None:
            parent = continued_run(run)
            if parent is not None:
                cli.fail(
                    PROG,
                    f"-i {trained_agent}: this continuation of {parent} stopped before its first checkpoint; "
                    f"resume from the folder it continues: -i {newest_resumable(parent, env_id)}",
                )
            cli.fail(PROG, f"-i {trained_agent}: no checkpoint ({CHECKPOINT_GLOB}) or final model in this folder")
        model = newest
        if checkpoint_step(model) is None and not is_complete(model):
            # Said once the state is known to be this folder's: a superseded folder's checkpoints are there, but
            # incomplete (a continuation took their buffers), and the error below names the folder to use.
            note = f"{PROG}: no complete checkpoint ({CHECKPOINT_GLOB}) in {run}: resuming from the final model {model}"
    elif trained_agent.endswith(".zip") and os.path.isfile(trained_agent):
        model, run = Path(trained_agent), Path(trained_agent).parent
        if model.name == final_model(run, env_id or "").name and not is_complete(model):
            # Stopped with Ctrl-C (its checkpoint holds the buffer), or killed during the final save.
            newest = newest_state(run, env_id)
            if newest is not None and newest != model:
                print(
                    f"{PROG}: {model.name} has no complete state beside it: resuming from {newest}, "
                    "the newest complete checkpoint"
                )
                model = newest
    else:
        cli.fail(PROG, f"-i {trained_agent}: not a model .zip file or a run folder")
    files = files_of_model(model)
    if not files["replay_buffer"].is_file() and not files["rng_state"].is_file():
        newer = newest_resumable(run, env_id)
        if newer != run.resolve():
            # A continuation saved a newer state and deleted this one's buffers: resuming here would start empty.
            cli.fail(
                PROG,
                f"-i {trained_agent}: its replay buffer and RNG state were superseded by the continuation "
                f"{newer}; resume the run from there: -i {newer}",
            )
    if note is not None:
        print(note)
    config = settings_file(run, env_id or "", "config.yml")
    return str(model), (str(config) if use_run_config and config.is_file() else None)


def newest_resumable(run: Path, env_id: str | None) -> Path:
    """The folder of ``run``'s chain that holds its newest resumable state: its newest continuation with a
    checkpoint or final model, else ``run``."""
    newest = newest_continuation(run)
    chain = [newest]
    while chain[-1] != run.resolve() and (parent := continued_run(chain[-1])) is not None:
        chain.append(parent)
    for folder in chain:
        if newest_state(folder, env_id) is not None:
            return folder
    return run.resolve()


def keep_run_seed(argv: list[str], seed: str | None, args_file: Path) -> list[str]:
    """``argv`` with the resumed run's seed (from its ``args.yml``) when ``--seed`` was not given: a continuation is
    the same seed (rl_zoo3 would draw a new one), so its ``args.yml`` and ``plot`` see one run, not two seeds. An
    ``args.yml`` that cannot be read as data is one error line (as under ``plot`` and ``evaluate``); a folder without
    one, or with no seed in it, gets a new seed with a warning that says so.

    :param argv: the command line.
    :param seed: the ``--seed`` value given, or ``None``.
    :param args_file: the resumed run's ``{ID}/args.yml``.
    """
    if not args_file.is_file():
        if seed is None:  # a folder rl_zoo3 did not write (or a damaged one): say that the seed is a new one
            print(f"{PROG}: WARNING: no {args_file}: the run's seed is unknown, so a new one is drawn (pass --seed)")
        return argv
    try:
        settings = read_settings(args_file)  # rl_zoo3's OrderedDict, read as data
    except UnsafeFileError as e:
        cli.fail(PROG, f"-i: {e}")
    except (OSError, yaml.YAMLError) as e:
        cli.fail(PROG, f"-i: cannot read the run's seed from {args_file}: {' '.join(str(e).split())}")
    if not isinstance(settings, dict):
        cli.fail(PROG, f"-i: {args_file} is not a mapping of rl_zoo3's arguments; cannot read the run's seed")
    recorded = settings.get("seed")
    if recorded is None:
        if seed is None:
            print(f"{PROG}: WARNING: {args_file} records no seed, so a new one is drawn (pass --seed)")
        return argv
    if seed is None:
        print(f"{PROG}: continuing with the run's seed {recorded} (from {args_file})")
        return [*argv, "--seed", str(recorded)]
    if str(recorded) != seed:
        print(f"{PROG}: WARNING: --seed {seed} differs from the resumed run's seed {recorded} ({args_file})")
    return argv


#: rl_zoo3's ``key:value`` options (its StoreDict ``eval``s each value), by the ExperimentManager argument they fill.
DICT_OPTIONS = {
    "hyperparams": ("-params", "--hyperparams"),
    "env_kwargs": ("--env-kwargs",),
    "eval_env_kwargs": ("--eval-env-kwargs",),
}


def check_params(items: list[str], option: str = "-params") -> dict[str, Any]:
    """Read ``key:value`` words as data (:func:`~sb3_core.zoo.safe_files.parse_literal`; rl_zoo3 would ``eval``
    them): one error line for a word that is not ``key:value`` or whose value is not a literal.

    :param items: the ``key:value`` words after ``option``.
    :param option: the option, for the message.
    :return: the mapping, values as Python objects.
    """
    try:
        return parse_key_values(items, option)
    except UnsafeFileError as e:
        cli.fail(PROG, str(e))
        raise  # unreachable: cli.fail exits


def take_dict_options(argv: list[str]) -> tuple[list[str], dict[str, dict[str, Any] | None]]:
    """``argv`` without ``-params``, ``--env-kwargs`` and ``--eval-env-kwargs``, and their values read as data
    (``None`` for an option not given), given to :class:`~sb3_core.zoo.experiment.CoreExperimentManager` instead
    of rl_zoo3's ``eval``.

    :param argv: the command line.
    """
    values: dict[str, dict[str, Any] | None] = {}
    for dest, names in DICT_OPTIONS.items():
        given = [arg for arg in argv if arg in names or arg.startswith(tuple(f"{n}=" for n in names))]
        if not given:
            values[dest] = None
            continue
        last = given[-1]
        items = [last.partition("=")[2]] if "=" in last else cli.option_values(argv, names)
        values[dest] = check_params(items, last.partition("=")[0])
        argv = cli.remove_option(argv, names)
    return argv, values


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-train``)."""
    import rl_zoo3.train

    argv = list(sys.argv[1:] if argv is None else argv)
    user_argv = tuple(argv)
    argv, update_threads_file = take_update_threads_file(argv)
    cli.register_algorithms()
    argv, explicit_cli, run_config = prepare_argv(argv)
    argv, dict_options = take_dict_options(argv)
    managers = _ManagerFactory(
        dict_options,
        explicit_cli=explicit_cli,
        run_config=run_config,
        user_argv=user_argv,
        update_threads_file=update_threads_file,
    )
    # rl_zoo3's train() parses sys.argv (it takes no argument list).
    saved_argv, sys.argv = sys.argv, [PROG, *argv]
    terminated = _TerminationAsInterrupt()
    try:
        with terminated, _rl_zoo3_builds(managers):
            rl_zoo3.train.train()
    except ConfigError as e:
        managers.remove_if_empty()
        cli.fail(PROG, str(e))
    except OSError as e:
        if e.errno not in _WRITE_ERRNOS:
            raise
        _report_write_failure(e, managers.manager)
    except TrainingDivergedError as e:
        # Raised inside learn(): rl_zoo3 saves no final model, so the run's checkpoints are the last good state.
        print(
            f"{PROG}: error: {e}; stopped, nothing saved after it (the run's checkpoints stay in {managers.save_path})",
            file=sys.stderr,
        )
        raise SystemExit(1) from None
    except KeyboardInterrupt:
        managers.remove_if_empty()
        save_path, manager = managers.save_path, managers.manager  # a save path only once the manager is made
        checkpoint = newest_complete_state(save_path, manager.env_name.gym_id) if save_path else None
        if checkpoint is not None:
            # Ctrl-C (or SIGTERM) while the final model and state were saved: the newest complete state resumes.
            print(
                f"{PROG}: interrupted while saving; the newest complete state is {checkpoint}. "
                f"Resume with: {managers.manager.resume_command()}",
                file=sys.stderr,
            )
        else:
            # Ctrl-C before training started (while envs or the model were built): nothing to resume.
            print(f"{PROG}: interrupted before training started", file=sys.stderr)
        raise SystemExit(128 + int(terminated.received) if terminated.received else 130) from None
    except BaseException:
        managers.remove_if_empty()
        raise
    finally:
        sys.argv = saved_argv
    # The run folder is claimed when the manager is made: a mode that trains nothing there (-optimize) leaves it empty.
    managers.remove_if_empty()
    if terminated.received:
        # Saved like Ctrl-C; the exit status still says the process was terminated (128 + SIGTERM), as a
        # scheduler expects.
        raise SystemExit(128 + int(terminated.received))
    if managers.manager is not None and managers.manager.interrupted:
        # Ctrl-C: 128 + SIGINT, as a shell reports it, so `train && evaluate` and seed loops stop on a stopped run.
        raise SystemExit(128 + signal.SIGINT)


class _ManagerFactory:
    """Makes the :class:`~sb3_core.zoo.experiment.CoreExperimentManager` that ``rl_zoo3.train.train()`` asks for:
    rl_zoo3's arguments, with this command line's options as the manager's own constructor arguments; keeps it for
    what :func:`main` does after the run (the run folder to remove, the resume command of an error line).

    :param dict_options: ``-params``, ``--env-kwargs`` and ``--eval-env-kwargs`` read as data
        (:func:`take_dict_options`; ``None``: not given). They were taken off rl_zoo3's command line, so that it
        ``eval``s none of them; given in place of its (empty) ones, and recorded in ``args.yml``.
    :param options: the manager's keyword arguments (``explicit_cli``, ``run_config``, ``user_argv``,
        ``update_threads_file``).
    """

    def __init__(self, dict_options: dict[str, dict[str, Any] | None], **options: Any) -> None:
        self.dict_options = dict_options
        self.options = options
        #: The manager made, once made.
        self.manager: Any = None

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from rl_zoo3.exp_manager import ExperimentManager

        from sb3_core.zoo.experiment import CoreExperimentManager

        bound = inspect.signature(ExperimentManager).bind(*args, **kwargs)
        for name, value in self.dict_options.items():
            if value is not None:
                bound.arguments[name] = value
                setattr(bound.arguments["args"], name, value)  # what args.yml records
        self.manager = CoreExperimentManager(*bound.args, **bound.kwargs, **self.options)
        return self.manager

    @property
    def save_path(self) -> str | None:
        """The run folder of the manager made (``None`` before one was)."""
        return None if self.manager is None else self.manager.save_path

    def remove_if_empty(self) -> None:
        """Remove the run folder if it holds nothing (:func:`_remove_if_empty`), and then the folders above it that
        making it created (``-f``, its algorithm folder) if they are empty too."""
        _remove_if_empty(self.save_path)
        if self.save_path is None or os.path.isdir(self.save_path):
            return
        for folder in getattr(self.manager, "created_folders", []):
            try:
                os.rmdir(folder)  # only an empty folder: another run started into it keeps it
            except OSError:
                break


@contextlib.contextmanager
def _rl_zoo3_builds(factory: _ManagerFactory) -> Iterator[None]:
    """While active, ``rl_zoo3.train.train()`` builds its manager with ``factory``.

    rl_zoo3's ``train()`` parses the command line and builds the manager in one function, naming the class as a
    global of its module, with no argument or hook to pass another: setting that global is the one way to hand in
    a manager of ours short of copying its parser (some 60 options). Put back on the way out.
    """
    import rl_zoo3.train

    previous = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = factory  # type: ignore[misc,assignment]
    try:
        yield
    finally:
        rl_zoo3.train.ExperimentManager = previous  # type: ignore[misc]


#: Errors of a write that the user can fix (space, quota, file size limit, permissions, read-only file system).
_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EACCES, errno.EPERM, errno.EROFS})


def _report_write_failure(error: OSError, manager: Any) -> None:
    """One line for a write that failed (full disk, quota, no permission): the path, what was kept, how to resume.
    A final model cut off mid-write is deleted, so that ``-i`` falls back to the last complete checkpoint."""
    from sb3_core.model_file import ModelFileError, check_model_file

    save_path = Path(manager.save_path) if manager is not None else None
    kept, state = "nothing resumable yet", None
    where = error.filename or "a file"
    if save_path is not None:
        final = final_model(save_path, manager.env_name.gym_id)
        if final.exists():
            try:
                check_model_file(final)
            except ModelFileError:
                final.unlink(missing_ok=True)
                if error.filename is None:  # rl_zoo3's save of it: its failed write() named no file
                    where = str(final)
        state = newest_complete_state(save_path, manager.env_name.gym_id)
        if state is not None:
            what = (
                "the last complete checkpoint" if checkpoint_step(state) is not None else "the complete final state of"
            )
            kept = f"{what} {state}"
        _remove_if_empty(str(save_path))
    resume = ""
    if state is not None:
        resume = f"; free space (or fix the permissions), then resume with: {manager.resume_command()}"
    print(f"{PROG}: error: cannot write {where}: {error.strerror}; kept {kept}{resume}", file=sys.stderr)
    raise SystemExit(1) from None


class Preempted(KeyboardInterrupt):
    """SIGTERM (``timeout``, ``docker stop``, Slurm and Ray preemption), handled as Ctrl-C."""


class _TerminationAsInterrupt:
    """While active (in the main thread), SIGTERM raises :class:`Preempted` (so the run saves its resumable
    checkpoint and prints ``Resume with:``, as on Ctrl-C); a second SIGTERM is ignored, so the save completes."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        import signal

        self.received = signum
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print(f"{PROG}: terminated (signal {signum}): saving a resumable checkpoint, as on Ctrl-C", file=sys.stderr)
        raise Preempted()

    def __enter__(self) -> _TerminationAsInterrupt:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)


def take_update_threads_file(argv: list[str]) -> tuple[list[str], str | None]:
    """``argv`` without ``--update-threads-file FILE`` (rl_zoo3 does not know it), and its value (``None`` if absent).

    :param argv: the command line.
    """
    if "--update-threads-file" not in argv:
        return argv, None
    i = argv.index("--update-threads-file")
    if i + 1 >= len(argv) or argv[i + 1].startswith("-"):
        cli.fail(PROG, "--update-threads-file: expected a file path")
    return argv[:i] + argv[i + 2 :], argv[i + 1]


def _seed_given(argv: list[str]) -> str | None:
    """The ``--seed`` value of the command line; ``None`` when absent or negative (rl_zoo3: draw one)."""
    values = cli.option_values(argv, ("--seed",))
    values += [word.partition("=")[2] for word in argv if word.startswith("--seed=")]
    return values[-1] if values and not values[-1].startswith("-") else None


def _remove_if_empty(save_path: str | None) -> None:
    # A failed or interrupted start would leave a numbered folder with no results, which breaks `plot RUN_*`
    # globs and shifts the next run's number.
    if save_path and os.path.isdir(save_path) and is_empty_run(save_path):
        shutil.rmtree(save_path, ignore_errors=True)


if __name__ == "__main__":
    main()
