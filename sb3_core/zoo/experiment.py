"""rl_zoo3's ExperimentManager with this project's protocol: validation-split evaluation, checks, logs and resume.

What it changes, and why:

* ``env_kwargs``: ``--env-kwargs`` updates the YAML mapping key by key (rl_zoo3 replaces it whole, which would drop
  the image size). The evaluation env gets ``env_kwargs``, then the YAML ``eval_env_kwargs`` (the DCS validation
  split), then ``--eval-env-kwargs``. The merged mappings are what ``config.yml``/``args.yml`` record.
* ``eval_freq``, ``n_eval_episodes``, ``save_freq`` in the YAML are defaults for the CLI flags.
* Every key, value type and env kwarg is checked first; a mistake is one :class:`ConfigError` line. The classes
  ``callback``, ``env_wrapper``, ``vec_env_wrapper`` and ``policy`` name are checked before rl_zoo3 imports and
  calls them (:mod:`sb3_core.zoo.named_classes`).
* Evaluation envs are seeded ``seed + EVAL_SEED_OFFSET``; a resumed run's envs ``seed + step``, so neither replays
  a training episode.
* ``--save-freq`` writes resumable checkpoints (:mod:`sb3_core.zoo.checkpoint`) instead of model-only ones, and
  every run writes ``progress.csv`` and the ``time/*`` breakdown: every env it builds is a
  :class:`~sb3_core.zoo.timing.StepTimingVecEnv`, and evaluations and checkpoints run as the children of the
  :class:`~sb3_core.zoo.timing.TimingCallback` (nothing of the env, the buffer or a callback is replaced).
* ``-i CHECKPOINT.zip`` restores model, optimizers, replay buffer and RNG states, keeps the step counter and trains
  up to the same ``n_timesteps`` total; ``evaluations.npz`` of the new run folder continues the old one, and its
  evaluations and checkpoints fall on the same steps as in an uninterrupted run. A final model zip resumes at the
  step saved inside it. Without ``-conf``, the hyperparameters are the resumed run's own ``config.yml``
  (:attr:`CoreExperimentManager.run_config`). ``args.yml`` records the continuation: ``continues_run`` (the
  folder continued, relative to this one) and ``resume_step``; ``sb3_core.zoo.train`` passes on the run's seed.
* Ctrl-C (``KeyboardInterrupt``) during training writes a resumable checkpoint besides rl_zoo3's final model, and
  prints the command that resumes it (the user's own flags, ``-i`` pointing at the run); a finished run with
  checkpoints (``--save-freq``) or ``--save-replay-buffer`` writes its final resumable state
  (:func:`~sb3_core.zoo.checkpoint.save_final_state`). One resumable state is kept per run: a newer one deletes
  the older replay buffers, also those of the folder a continuation continues.
* ``config.yml``/``args.yml`` record the ``n_timesteps``, ``eval_freq``, ``n_eval_episodes`` and ``save_freq`` the
  run used (rl_zoo3 records its CLI defaults, e.g. ``eval_freq: 25000`` where the YAML said 1250).
* ``-P`` shows :class:`~sb3_core.zoo.progress_display.TrainingProgressCallback` (steps and updates) instead of SB3's bar.
* ``--update-threads-file FILE`` (written by the sweep): the updates take the torch threads the file names
  (:class:`~sb3_core.zoo.callbacks.UpdateThreadsCallback`).

The manager's own settings are constructor arguments (:class:`CoreExperimentManager`); ``sb3_core.zoo.train`` hands
rl_zoo3's ``train()`` a factory that passes them.

rl_zoo3 is steered through overridden methods that call up with the manager as it is, or, where its method has no
seam for what changes, the piece is owned here outright and calls nothing of it: building the envs
(:mod:`sb3_core.zoo.run_envs`: the seeds and verbosity differ per env, normalization statistics are read safely),
reading a Python config (:meth:`CoreExperimentManager._read_python_config`), loading the agent, ``learn`` (the step
counter kept, Ctrl-C remembered) and the final save (the replay buffer written with its RNG states).
"""

from __future__ import annotations

import collections
import importlib
import os
import pprint
import re
import runpy
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CheckpointCallback,
    EvalCallback,
    ProgressBarCallback,
)
from stable_baselines3.common.vec_env import VecEnv

from sb3_core.errors import TrainingDivergedError
from sb3_core.zoo import protocol
from sb3_core.zoo.callbacks import (
    AtomicEvalCallback,
    CSVLoggerCallback,
    DivergenceCallback,
    EarlyRowsCallback,
    ResumableCheckpointCallback,
    UpdateThreadsCallback,
    preload_evaluations,
)
from sb3_core.zoo.checkpoint import (
    drop_resumable_state,
    is_complete,
    load_training_state,
    prune_checkpoints,
    save_checkpoint,
    save_final_state,
)
from sb3_core.zoo.config_files import ConfigError, no_entry_message, read_config
from sb3_core.zoo.hyperparams import LITERAL_KEYS, RUN_KEYS, check_env_kwargs, check_hyperparams
from sb3_core.zoo.named_classes import NamedClassError, check_named_classes
from sb3_core.zoo.progress_display import TrainingProgressCallback
from sb3_core.zoo.run_envs import EnvSettings, build_envs
from sb3_core.zoo.runs import (
    EVALUATIONS_FILE,
    PROGRESS_FILE,
    files_of_model,
    final_model,
    final_state_files,
    model_step,
    read_settings,
    vec_normalize_file,
)
from sb3_core.zoo.safe_files import UnsafeFileError, load_pickle, parse_literal
from sb3_core.zoo.timing import StepTimingVecEnv, TimingCallback

#: CLI flag (as an argparse dest) -> the YAML key that gives its default (also the ExperimentManager attribute).
_CLI_DEFAULTS = {"eval_freq": "eval_freq", "eval_episodes": "n_eval_episodes", "save_freq": "save_freq"}


class CoreExperimentManager(ExperimentManager):
    """rl_zoo3's ExperimentManager plus the protocol above.

    Takes rl_zoo3's arguments (``args``, ``algo``, ``env_id``, ``log_folder``, ... as ``rl_zoo3.train`` passes them)
    and these, keyword only:

    :param explicit_cli: which of ``eval_freq``, ``eval_episodes`` and ``save_freq`` (argparse dests) the command line
        gave: those keep the value passed; the others take the config's ``eval_freq``, ``n_eval_episodes`` and
        ``save_freq`` where it has them.
    :param run_config: the ``config.yml`` of the run being resumed, when it serves as the config (``-i`` without
        ``-conf``); ``config`` is then that file.
    :param user_argv: the command line as the user typed it (without the program), for the printed resume command.
    :param update_threads_file: ``--update-threads-file``: the file that sets the updates' torch threads as the run
        goes (:class:`~sb3_core.zoo.callbacks.UpdateThreadsCallback`); ``None``: the run's own threads throughout.
    """

    def __init__(
        self,
        *args: Any,
        explicit_cli: frozenset[str] = frozenset(),
        run_config: str | None = None,
        user_argv: Sequence[str] = (),
        update_threads_file: str | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.explicit_cli = frozenset(explicit_cli)
        self.run_config = run_config
        self.user_argv = tuple(user_argv)
        self.update_threads_file = update_threads_file
        #: Whether training was stopped with Ctrl-C (a resumable checkpoint is then written).
        self.interrupted = False
        self._used: dict[str, int] = {}
        self._resume_state: dict[str, Any] | None = None
        if self.continue_training:
            rng_path = files_of_model(self.trained_agent)["rng_state"]
            if rng_path.is_file():
                try:
                    self._resume_state = load_pickle(rng_path, "RNG state")
                except UnsafeFileError as e:
                    raise ConfigError(str(e)) from None
                if not isinstance(self._resume_state, dict) or "num_timesteps" not in self._resume_state:
                    raise ConfigError(f"{rng_path}: not an RNG state (no num_timesteps in it); cannot resume from it")
        #: The folders above the run folder that making it created, deepest first (see :meth:`_claim_run_folder`).
        self.created_folders: list[str] = []
        # Last, when nothing else can fail: a manager that was not made leaves no folder behind.
        self._claim_run_folder()
        if self.continue_training:
            # args.yml records the continuation, so the parts of one run can be joined (seed, curve, steps).
            previous = os.path.dirname(os.path.abspath(self.trained_agent))
            self.args.continues_run = _relative_to(previous, self.save_path)
            self.args.resume_step = self.resume_step

    def _claim_run_folder(self) -> None:
        """Create the run folder ``{ID}_{k}`` now, atomically, taking the next free ``k`` if another run (a seed
        launched at the same moment into the same ``-f``) took it first: rl_zoo3 picks ``k`` when the manager is made
        and creates the folder much later, so parallel launches all wrote into ``_1``."""
        match = re.fullmatch(r"(?P<stem>.*_)(?P<k>\d+)", self.save_path)
        if match is None:  # rl_zoo3's --uuid suffix: unique already
            return
        # The folders above the run that this start makes (``-f`` and its algorithm folder, when new): a start that
        # fails removes them with its empty run folder, so a typo leaves no empty ``logs/coresac/`` behind.
        folder = os.path.abspath(self.log_path)
        while not os.path.isdir(folder) and os.path.dirname(folder) != folder:
            self.created_folders.append(folder)
            folder = os.path.dirname(folder)
        os.makedirs(self.log_path, exist_ok=True)
        k = int(match["k"])
        while True:
            candidate = f"{match['stem']}{k}"
            try:
                os.mkdir(candidate)
                break
            except FileExistsError:
                k += 1
            except FileNotFoundError:  # a failed start beside this one removed the new folders above: make them again
                os.makedirs(self.log_path, exist_ok=True)
        self.save_path, self.params_path = candidate, f"{candidate}/{self.env_name}"

    @property
    def resume_step(self) -> int:
        """The step count of the checkpoint being resumed (0 when not resuming or unknown)."""
        if not self.continue_training:
            return 0
        if self._resume_state:
            return int(self._resume_state["num_timesteps"])
        # A final model (its name has no step) of a run without an RNG state file: the step saved inside it.
        return model_step(self.trained_agent) or 0

    # ------------------------------------------------------------------------------------------------ config
    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        env_id = self.env_name.gym_id
        where = f"{env_id} in {self.config}"
        if self.run_config is not None and os.path.abspath(self.config) == os.path.abspath(self.run_config):
            hyperparams, saved, listing = self._select_entry({env_id: self._read_run_config()})
        elif self.config.endswith((".yml", ".yaml")):
            hyperparams, saved, listing = self._select_entry(read_config(self.config))
        else:
            hyperparams, saved, listing = self._read_python_config()
        for key in LITERAL_KEYS:
            # rl_zoo3 eval()s these when they are strings (a config's `policy_kwargs: "dict(...)"`): read them as
            # data here, so it is handed the value and evaluates nothing.
            if isinstance(hyperparams.get(key), str):
                try:
                    hyperparams[key] = parse_literal(hyperparams[key])
                except UnsafeFileError as e:
                    raise ConfigError(f"{key} ({where}): {e}") from None
        cli_keys = frozenset(self.custom_hyperparams or ())
        check_hyperparams(hyperparams, ALGOS[self.algo], where, cli_keys=cli_keys)
        try:
            # Before rl_zoo3's _preprocess_hyperparams imports and calls the callbacks and wrappers these name.
            packages = getattr(self.args, "gym_packages", None) or ()
            check_named_classes(hyperparams, where, packages, cli_keys=cli_keys)
        except NamedClassError as e:
            raise ConfigError(str(e)) from None

        # --env-kwargs updates the entry's env_kwargs key by key (rl_zoo3 would replace the mapping whole).
        cli_env_kwargs = self.env_kwargs
        env_kwargs = {**(hyperparams.get("env_kwargs") or {}), **cli_env_kwargs}
        eval_env_kwargs = {
            **env_kwargs,
            **(hyperparams.get("eval_env_kwargs") or {}),
            **(self._eval_env_kwargs_args or {}),
        }
        # Each mapping is checked where it was written, so a typo on the command line is not blamed on the file.
        check_env_kwargs(env_id, hyperparams.get("env_kwargs"), f"env_kwargs, {where}")
        check_env_kwargs(env_id, cli_env_kwargs, "from --env-kwargs")
        check_env_kwargs(env_id, hyperparams.get("eval_env_kwargs"), f"eval_env_kwargs, {where}")
        check_env_kwargs(env_id, self._eval_env_kwargs_args, "from --eval-env-kwargs")
        # rl_zoo3 lists the whole entry (about 55 lines) as it reads it: shown once the checks pass, so a mistake is
        # the one line the user sees.
        print(listing, end="")
        hyperparams["env_kwargs"] = saved["env_kwargs"] = env_kwargs
        saved["eval_env_kwargs"] = eval_env_kwargs
        self.env_kwargs, self.eval_env_kwargs = env_kwargs, eval_env_kwargs
        # args.yml is what enjoy reads the env kwargs from: record the merged ones.
        self.args.env_kwargs, self.args.eval_env_kwargs = env_kwargs, eval_env_kwargs

        for flag, key in _CLI_DEFAULTS.items():
            if key in hyperparams and flag not in self.explicit_cli:
                setattr(self, key, int(hyperparams[key]))
        # What the run uses, before create_callbacks divides the frequencies by n_envs (recorded by _save_config).
        self._used = {key: int(getattr(self, key)) for key in _CLI_DEFAULTS.values()}
        for key in RUN_KEYS:
            hyperparams.pop(key, None)
        return hyperparams, saved

    def _select_entry(self, entries: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], str]:
        """What rl_zoo3's ``read_hyperparameters`` makes of a config file, from its entries already read as data: the
        env ID's entry (else ``atari`` for an Atari ID, else ``default``), updated with the Optuna trial's values
        (``--storage``, ``--study-name``, ``--trial-id``) and then ``-params``.

        rl_zoo3's method reads the file itself (``yaml.safe_load`` of ``self.config``): handed the entries here, a
        resumed run's ``config.yml`` (read with the safe loader, its OrderedDict tags as data) needs no converted copy.

        :return: the hyperparameters, the sorted copy ``config.yml`` records, and the listing rl_zoo3 would print.
        """
        env_id = self.env_name.gym_id
        lines = [f"Loading hyperparameters from: {self.config}"]
        if env_id in entries:
            entry = entries[env_id]
        elif self._is_atari and "atari" in entries:
            entry = entries["atari"]
        elif "default" in entries:
            lines.append("Using 'default' hyperparameters")
            entry = entries["default"]
        else:
            # A resumed run's own config.yml (-i without -conf) has no -conf to drop.
            default = None if self.run_config else "Dropping -conf"
            raise ConfigError(no_entry_message(env_id, self.config, entries, self.algo, default))
        hyperparams = dict(entry or {})
        if self.storage and self.study_name and self.trial_id:
            lines.append("Loading from Optuna study...")
            hyperparams.update(self.load_trial(self.storage, self.study_name, self.trial_id))
        if self.custom_hyperparams is not None:
            hyperparams.update(self.custom_hyperparams)
        saved = collections.OrderedDict((key, hyperparams[key]) for key in sorted(hyperparams))
        lines.append("Default hyperparameters for environment (ones being tuned will be overridden):")
        lines.append(pprint.pformat(saved))
        return hyperparams, saved, "\n".join(lines) + "\n"

    def _read_python_config(self) -> tuple[dict[str, Any], dict[str, Any], str]:
        """A Python config's entries (a ``.py`` file's or an importable module's ``hyperparams`` mapping), selected
        and merged as a YAML config's are (:meth:`_select_entry`).

        Read here rather than by rl_zoo3's ``read_hyperparameters``, which replaces the entry's ``env_kwargs`` whole
        with ``--env-kwargs``, updates the module's own mapping in place and prints as it reads. The config's code runs
        as under rl_zoo3: only when the user names it with ``-conf`` (a run folder's config and a sweep grid's are
        read as YAML, never run).
        """
        try:
            if self.config.endswith(".py"):
                entries = runpy.run_path(self.config)["hyperparams"]
            else:
                entries = importlib.import_module(self.config).hyperparams
        except (AttributeError, KeyError) as e:
            # `-conf this` (a module without hyperparams): AttributeError; a .py file without it: KeyError.
            raise ConfigError(
                f"-conf {self.config}: cannot read its hyperparams ({type(e).__name__}: {e}); a Python config "
                "defines hyperparams = {env_id: {key: value, ...}}"
            ) from None
        if not isinstance(entries, Mapping):
            raise ConfigError(
                f"-conf {self.config}: its hyperparams is a {type(entries).__name__}; a Python config defines "
                "hyperparams = {env_id: {key: value, ...}}"
            )
        return self._select_entry(dict(entries))

    def _read_run_config(self) -> dict[str, Any]:
        """The one entry of a resumed run's ``config.yml`` (rl_zoo3's ``yaml.dump`` output), read as data."""
        try:
            # Written with OrderedDict tags; read as data, never as code.
            entry = _plain(read_settings(self.config))
        except (OSError, yaml.YAMLError, UnsafeFileError) as e:
            raise ConfigError(f"cannot read the resumed run's config {self.config}: {e}") from None
        if not isinstance(entry, dict):
            raise ConfigError(f"the resumed run's config {self.config} is not a mapping of hyperparameters")
        print(f"Resuming with the hyperparameters of the run: {self.config}")
        return entry

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        # Record what the run used, not rl_zoo3's CLI defaults: a resumed run (and a reader) takes them from here.
        used = {**self._used, "n_timesteps": int(self.n_timesteps)}
        saved_hyperparams.update(used)
        for key, value in used.items():
            setattr(self.args, {"n_eval_episodes": "eval_episodes"}.get(key, key), value)
        super()._save_config(saved_hyperparams)

    # ------------------------------------------------------------------------------------------------ envs
    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        # Built by sb3_core.zoo.run_envs, not by rl_zoo3's method, which reads the seed and verbosity from the manager
        # (ours differ per env) and unpickles a resumed run's normalization statistics.
        env_id = self.env_name.gym_id
        if self.is_robotics_env(env_id) or ("parking-v0" in env_id and not self.monitor_kwargs):
            self.monitor_kwargs = {"info_keywords": ("is_success",)}  # rl_zoo3: goal envs log their success rate
        settings = EnvSettings(
            env_id=env_id,
            env_kwargs=self.eval_env_kwargs if eval_env else self.env_kwargs,
            env_wrapper=self.env_wrapper,
            vec_env_class=self.vec_env_class,
            vec_env_kwargs=self.vec_env_kwargs,
            vec_env_wrapper=self.vec_env_wrapper,
            monitor_kwargs=self.monitor_kwargs,
            normalize_kwargs=dict(self.normalize_kwargs) if self.normalize else None,
            frame_stack=self.frame_stack,
        )
        offset = protocol.EVAL_SEED_OFFSET if eval_env else self.resume_step
        # Modulo 2**32: rl_zoo3 draws random seeds up to 2**32 - 1, and dm_control's RandomState takes no more.
        seed = None if self.seed is None else (self.seed + offset) % 2**32
        stats = vec_normalize_file(os.path.dirname(self.trained_agent), env_id) if self.continue_training else None
        try:
            env = build_envs(
                settings,
                n_envs,
                seed,
                monitor_dir=None if eval_env or no_log else self.save_path,
                eval_env=eval_env,
                normalize_stats=stats,
                verbose=0 if eval_env else self.verbose,  # the evaluation env's wrappers are the training env's
            )
        except UnsafeFileError as e:
            raise ConfigError(str(e)) from None
        # The time spent stepping, for TimingCallback's time/env_s. The evaluation env gets the wrapper too: SB3's
        # sync_envs_normalization walks the training and evaluation envs' wrappers side by side.
        return StepTimingVecEnv(env)

    # ------------------------------------------------------------------------------------------------ callbacks
    def create_callbacks(self) -> None:
        super().create_callbacks()
        previous_run = os.path.dirname(self.trained_agent) if self.continue_training else None
        # Calls the run made before the checkpoint: evaluations and checkpoints stay on an uninterrupted run's steps.
        calls_before = self.resume_step // self.n_envs
        for i, callback in enumerate(self.callbacks):
            if isinstance(callback, ProgressBarCallback):
                # Stays first: rl_zoo3's learn() ends callbacks[0] to close the bar.
                callback = TrainingProgressCallback()
            elif isinstance(callback, CheckpointCallback):
                callback = ResumableCheckpointCallback(
                    self.save_freq, self.save_path, verbose=self.verbose, supersedes=previous_run
                )
                callback.n_calls = calls_before
            elif type(callback) is EvalCallback:
                # The same evaluation, its evaluations.npz written atomically (a kill cannot truncate the curve).
                callback = _atomic_eval_callback(callback)
            if isinstance(callback, EvalCallback) and self.continue_training and self.resume_step:
                callback.n_calls = calls_before
                previous = os.path.join(os.path.dirname(self.trained_agent), EVALUATIONS_FILE)
                copied = preload_evaluations(callback, previous, self.resume_step)  # written at training start
                if copied and self.verbose:
                    print(f"Continuing {previous}: {copied} evaluations up to step {self.resume_step}")
            self.callbacks[i] = callback
        keep_first = 1 if self.callbacks and isinstance(self.callbacks[0], TrainingProgressCallback) else 0
        first, rest = self.callbacks[:keep_first], self.callbacks[keep_first:]
        # Evaluations and checkpoints run as the timing callback's children, which time them apart from acting.
        # An evaluation and a checkpoint at the same step: the evaluation first, so the checkpoint's continuation
        # (which copies the evaluations up to its step) has it; a kill between the two lost it for good.
        timed: list[BaseCallback] = [c for c in rest if isinstance(c, EvalCallback)]
        timed += [c for c in rest if isinstance(c, ResumableCheckpointCallback)]
        rest = [c for c in rest if not isinstance(c, (EvalCallback, ResumableCheckpointCallback))]
        self.callbacks = [
            *first,
            *rest,
            CSVLoggerCallback(os.path.join(self.save_path, PROGRESS_FILE)),
            TimingCallback(timed),
            EarlyRowsCallback(),
            DivergenceCallback(),
        ]
        if self.update_threads_file:
            self.callbacks.append(UpdateThreadsCallback(self.update_threads_file))

    # ------------------------------------------------------------------------------------------------ resume
    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        # rl_zoo3's, without unpickling anything of the zip or of replay_buffer.pkl: the run's hyperparameters
        # (passed to load) stand in for the zip's pickled entries (schedules, train_freq), the env for its spaces.
        from sb3_core.model_file import ModelFileError, load_checked
        from sb3_core.save_util import safe_custom_objects

        print("Loading pretrained agent")
        del hyperparams["policy"]
        policy_kwargs = hyperparams.pop("policy_kwargs", None)
        cls = ALGOS[self.algo]
        try:
            custom_objects = safe_custom_objects(
                self.trained_agent, cls, env.observation_space, env.action_space, policy_kwargs=policy_kwargs
            )
        except ModelFileError as e:
            raise ConfigError(str(e)) from None
        try:
            # Checked for SB3's own classes (sac, ...) as CoReSAC.load checks: a damaged file or a state dict that
            # torch's weights-only load refuses is one line.
            model = load_checked(
                cls.load,
                self.trained_agent,
                env=env,
                seed=self.seed,
                tensorboard_log=self.tensorboard_log,
                verbose=self.verbose,
                device=self.device,
                custom_objects=custom_objects,
                **hyperparams,
            )
        except ModelFileError as e:
            raise ConfigError(str(e)) from None
        try:  # the replay buffer (a final model's replay_buffer.pkl too) and RNG states, unpickled safely
            load_training_state(model, self.trained_agent, verbose=self.verbose)
        except UnsafeFileError as e:
            raise ConfigError(str(e)) from None
        # The loaded _last_obs belongs to the killed process's envs: reset the new ones at learn().
        model._last_obs = None
        return model

    def learn(self, model: BaseAlgorithm) -> None:
        """rl_zoo3's ``learn`` (Ctrl-C stops training, then the model is saved), plus: a resumed run keeps its step
        counter and trains up to the same total, and Ctrl-C is remembered so a resumable checkpoint is written."""
        if self.algo == "ars":
            super().learn(model)
            return
        steps = self.n_timesteps
        kwargs: dict[str, Any] = {}
        if self.continue_training:
            steps = self.n_timesteps - model.num_timesteps
            trained = Path(self.trained_agent)
            finished = trained == final_model(trained.parent, self.env_name.gym_id) and is_complete(trained)
            if steps <= 0 and finished:
                # Nothing to train: say so before anything is written (rl_zoo3 would save a copy of the model).
                raise ConfigError(
                    f"-i {self.trained_agent}: the run is at step {model.num_timesteps}, already at its "
                    f"n_timesteps {self.n_timesteps}; pass -n N (a total, more than "
                    f"{model.num_timesteps}) to train it further"
                )
            print(f"Resuming at step {model.num_timesteps}: {max(steps, 0)} steps left to {self.n_timesteps}")
            if steps <= 0:
                # A checkpoint at the last step whose final save was cut short: a learn() of no steps starts and
                # ends the callbacks (the curve it continues is written, an evaluation cut short redone), then
                # rl_zoo3 writes the final model and state.
                print("The run's training is done; writing its final model and state")
                steps = 0
            # rl_zoo3 restarts the step counter on -i; keep it, so the run ends at the same total step count.
            kwargs["reset_num_timesteps"] = False
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(steps, **kwargs)
        except KeyboardInterrupt:
            self.interrupted = True
        except ValueError as e:
            # torch.distributions validates its parameters: NaN weights surface as a tensor dump from Normal.
            if "Expected parameter" not in str(e):
                raise
            raise TrainingDivergedError(
                f"the policy's action distribution got non-finite parameters at agent step "
                f"{model.num_timesteps}: training diverged (learning rates too high, or "
                "non-finite observations or rewards)"
            ) from None
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            try:
                if model.env is not None:
                    model.env.close()
            except EOFError:  # a subprocess env already gone (Ctrl-C reaches the workers too)
                pass

    def hyperparameters_optimization(self) -> None:
        try:
            super().hyperparameters_optimization()
        except ImportError as e:
            # rl_zoo3 writes the trials report with pandas, after the study has run and printed its best trial.
            if "pandas" not in str(e):
                raise
            raise ConfigError("-optimize finished, but writing its report needs pandas: pip install pandas") from None

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        # An interrupted learn() ended no callback: those observing the updates leave the model's update_observers.
        for callback in self.callbacks:
            # Started callbacks only (learn() may have had nothing left to train).
            if isinstance(callback, (TimingCallback, TrainingProgressCallback)) and getattr(callback, "model", None):
                callback._on_training_end()
        final_state = not self.interrupted and (self.save_freq > 0 or self.save_replay_buffer)
        # rl_zoo3's save, owned here: a finished run's replay_buffer.pkl is written below, atomically and with the RNG
        # states that go with it (rl_zoo3 writes it in place); after Ctrl-C the one --save-replay-buffer asked for.
        print(f"Saving to {self.save_path}")
        model.save(final_model(self.save_path, self.env_name.gym_id))
        if self.save_replay_buffer and not final_state and hasattr(model, "save_replay_buffer"):
            print("Saving replay buffer")
            model.save_replay_buffer(final_state_files(self.save_path)["replay_buffer"])
        if self.normalize:  # the running statistics, which acting with the model needs
            vec_normalize = model.get_vec_normalize_env()
            assert vec_normalize is not None
            vec_normalize.save(str(vec_normalize_file(self.save_path, self.env_name.gym_id)))
        if self.interrupted:
            # Ctrl-C: also write what -i needs to continue (replay buffer, optimizers, RNG states).
            paths = save_checkpoint(model, self.save_path)
            prune_checkpoints(self.save_path, keep=1)
            print(f"Interrupted at step {model.num_timesteps}: wrote resumable checkpoint {paths['model']}")
            print(f"Resume with: {self.resume_command()}")
        elif final_state:
            # The final model's replay buffer and RNG states, so `-i RUN/{ID}.zip -n MORE` extends the run exactly;
            # they supersede every checkpoint's.
            save_final_state(model, self.save_path, final_model(self.save_path, self.env_name.gym_id))
            prune_checkpoints(self.save_path, keep=0)
        if (self.interrupted or final_state) and self.continue_training:
            drop_resumable_state(os.path.dirname(self.trained_agent))

    def resume_command(self) -> str:
        """The command that resumes this run: the user's own flags (``-P``, ``-conf``, ``-params``, ``-n``, ...),
        with ``-i`` naming this run folder."""
        argv, i = list(self.user_argv), 0
        while i < len(argv):  # drop the -i of the run this one continued
            if argv[i] in ("-i", "--trained-agent"):
                del argv[i : i + 2]
            elif argv[i].startswith(("-i=", "--trained-agent=")):
                del argv[i]
            else:
                i += 1
        if not argv:  # not started through sb3_core.zoo.train: what it needs at least
            argv = ["--algo", self.algo, "--env", self.env_name.gym_id, "-f", self.log_folder]
        return shlex.join(["python", "-m", "sb3_core.zoo.train", *argv, "-i", self.save_path])


def _atomic_eval_callback(callback: EvalCallback) -> AtomicEvalCallback:
    """An :class:`~sb3_core.zoo.callbacks.AtomicEvalCallback` with the settings of the ``EvalCallback`` rl_zoo3 made
    (its evaluation env, ``callback_on_new_best``, frequency, episodes, paths)."""
    return AtomicEvalCallback(
        callback.eval_env,
        callback_on_new_best=callback.callback_on_new_best,
        callback_after_eval=callback.callback,
        n_eval_episodes=callback.n_eval_episodes,
        eval_freq=callback.eval_freq,
        log_path=None if callback.log_path is None else os.path.dirname(callback.log_path),
        best_model_save_path=callback.best_model_save_path,
        deterministic=callback.deterministic,
        render=callback.render,
        verbose=callback.verbose,
        warn=callback.warn,
    )


def _relative_to(path: str, start: str) -> str:
    """``path`` relative to ``start`` (portable when the log folder moves); absolute where none exists."""
    try:
        return os.path.relpath(path, os.path.abspath(start))
    except ValueError:  # another drive on Windows
        return os.path.abspath(path)


def _plain(value: Any) -> Any:
    """``value`` with OrderedDicts as dicts and tuples as lists: a run's ``config.yml`` entry as the YAML config it
    came from reads (rl_zoo3's ``yaml.dump`` tagged them)."""
    if isinstance(value, (dict, collections.OrderedDict)):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value
