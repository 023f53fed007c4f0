"""rl_zoo3's ExperimentManager with this project's protocol: validation-split evaluation, checks, logs and resume.

What it changes, and why:

* ``env_kwargs``: ``--env-kwargs`` updates the YAML mapping key by key (rl_zoo3 replaces it whole, which would drop
  the image size). The evaluation env gets ``env_kwargs``, then the YAML ``eval_env_kwargs`` (the DCS validation
  split), then ``--eval-env-kwargs``. The merged mappings are what ``config.yml``/``args.yml`` record.
* ``eval_freq``, ``n_eval_episodes``, ``save_freq`` in the YAML are defaults for the CLI flags.
* Every key, value type and env kwarg is checked first; a mistake is one :class:`ConfigError` line.
* Evaluation envs are seeded ``seed + EVAL_SEED_OFFSET``; a resumed run's envs ``seed + step``, so neither replays
  a training episode.
* ``--save-freq`` writes resumable checkpoints (:mod:`sb3_core.zoo_checkpoint`) instead of model-only ones, and
  every run writes ``progress.csv`` and the ``time/*`` breakdown.
* ``-i CHECKPOINT.zip`` restores model, optimizers, replay buffer and RNG states, keeps the step counter and trains
  up to the same ``n_timesteps`` total; ``evaluations.npz`` of the new run folder continues the old one.
"""

from __future__ import annotations

import os
import pickle
from typing import Any

from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_core import zoo_protocol as protocol
from sb3_core.callbacks import CSVLoggerCallback, ResumableCheckpointCallback, TimingCallback, preload_evaluations
from sb3_core.hyperparams import RUN_KEYS, ConfigError, check_env_kwargs, check_hyperparams, read_config
from sb3_core.zoo_checkpoint import checkpoint_step, files_of_model, load_training_state

#: CLI flag (as an argparse dest) -> the YAML key that gives its default (also the ExperimentManager attribute).
_CLI_DEFAULTS = {"eval_freq": "eval_freq", "eval_episodes": "n_eval_episodes", "save_freq": "save_freq"}


class CoreExperimentManager(ExperimentManager):
    """rl_zoo3's ExperimentManager plus the protocol above. ``sb3_core.train`` installs it in ``rl_zoo3.train``."""

    #: CLI flags given explicitly (``eval_freq``, ``eval_episodes``, ``save_freq``); set by ``sb3_core.train``.
    explicit_cli: frozenset[str] = frozenset()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._resume_state: dict[str, Any] | None = None
        if self.continue_training:
            rng_path = files_of_model(self.trained_agent)["rng_state"]
            if rng_path.is_file():
                with open(rng_path, "rb") as f:
                    self._resume_state = pickle.load(f)

    @property
    def resume_step(self) -> int:
        """The step count of the checkpoint being resumed (0 when not resuming or unknown)."""
        if self._resume_state:
            return int(self._resume_state["num_timesteps"])
        return (checkpoint_step(self.trained_agent) or 0) if self.continue_training else 0

    # ------------------------------------------------------------------------------------------------ config
    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        where = f"{self.env_name.gym_id} in {self.config}"
        config_ids = read_config(self.config) if self.config.endswith((".yml", ".yaml")) else None
        if config_ids is not None and self.env_name.gym_id not in config_ids and "default" not in config_ids:
            raise ConfigError(f"no entry for env ID {self.env_name.gym_id!r} in {self.config}")
        # Keep rl_zoo3 from replacing the YAML env_kwargs with the CLI ones: merge them ourselves below.
        cli_env_kwargs, self.env_kwargs = self.env_kwargs, {}
        hyperparams, saved = super().read_hyperparameters()
        check_hyperparams(hyperparams, ALGOS[self.algo], where)

        env_kwargs = {**(hyperparams.get("env_kwargs") or {}), **cli_env_kwargs}
        eval_env_kwargs = {
            **env_kwargs,
            **(hyperparams.get("eval_env_kwargs") or {}),
            **(self._eval_env_kwargs_args or {}),
        }
        check_env_kwargs(self.env_name.gym_id, env_kwargs, f"env_kwargs, {where}")
        check_env_kwargs(self.env_name.gym_id, eval_env_kwargs, f"eval_env_kwargs, {where}")
        hyperparams["env_kwargs"] = saved["env_kwargs"] = env_kwargs
        saved["eval_env_kwargs"] = eval_env_kwargs
        self.env_kwargs, self.eval_env_kwargs = env_kwargs, eval_env_kwargs
        # args.yml is what enjoy reads the env kwargs from: record the merged ones.
        self.args.env_kwargs, self.args.eval_env_kwargs = env_kwargs, eval_env_kwargs

        for flag, key in _CLI_DEFAULTS.items():
            if key in hyperparams and flag not in self.explicit_cli:
                setattr(self, key, int(hyperparams[key]))
        for key in RUN_KEYS:
            hyperparams.pop(key, None)
        return hyperparams, saved

    # ------------------------------------------------------------------------------------------------ envs
    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        seed = self.seed
        offset = protocol.EVAL_SEED_OFFSET if eval_env else self.resume_step
        # Modulo 2**32: rl_zoo3 draws random seeds up to 2**32 - 1, and dm_control's RandomState takes no more.
        self.seed = None if seed is None else (seed + offset) % 2**32
        try:
            return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)
        finally:
            self.seed = seed

    # ------------------------------------------------------------------------------------------------ callbacks
    def create_callbacks(self) -> None:
        super().create_callbacks()
        for i, callback in enumerate(self.callbacks):
            if isinstance(callback, CheckpointCallback):
                self.callbacks[i] = ResumableCheckpointCallback(self.save_freq, self.save_path, verbose=self.verbose)
            elif isinstance(callback, EvalCallback) and self.continue_training and self.resume_step:
                previous = os.path.join(os.path.dirname(self.trained_agent), "evaluations.npz")
                copied = preload_evaluations(callback, previous, self.resume_step)
                if copied and self.verbose:
                    print(f"Continuing {previous}: {copied} evaluations up to step {self.resume_step}")
        timed = [c for c in self.callbacks if isinstance(c, (EvalCallback, ResumableCheckpointCallback))]
        self.callbacks += [CSVLoggerCallback(os.path.join(self.save_path, "progress.csv")), TimingCallback(timed)]

    # ------------------------------------------------------------------------------------------------ resume
    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        model = super()._load_pretrained_agent(hyperparams, env)
        load_training_state(model, self.trained_agent, verbose=self.verbose)
        # The loaded _last_obs belongs to the killed process's envs: reset the new ones at learn().
        model._last_obs = None  # type: ignore[assignment]
        return model

    def learn(self, model: BaseAlgorithm) -> None:
        if not self.continue_training:
            super().learn(model)
            return
        remaining = self.n_timesteps - model.num_timesteps
        print(f"Resuming at step {model.num_timesteps}: {max(remaining, 0)} steps left to {self.n_timesteps}")
        if remaining <= 0:
            return
        # rl_zoo3 restarts the step counter on -i; keep it, so the run ends at the same total step count.
        kwargs: dict[str, Any] = {"reset_num_timesteps": False}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(remaining, **kwargs)
        except KeyboardInterrupt:
            pass
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            if model.env is not None:
                model.env.close()

    def hyperparameters_optimization(self) -> None:
        try:
            super().hyperparameters_optimization()
        except ImportError as e:
            # rl_zoo3 writes the trials report with pandas, after the study has run and printed its best trial.
            if "pandas" not in str(e):
                raise
            raise ConfigError("-optimize finished, but writing its report needs pandas: pip install pandas") from None

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        # After an interrupted learn() the timing hooks may still sit on the buffer: take them off before pickling.
        for callback in self.callbacks:
            if isinstance(callback, TimingCallback):
                callback._on_training_end()
        super().save_trained_model(model)
