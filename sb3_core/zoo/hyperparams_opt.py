"""Optuna search space for CoReSAC (``python -m sb3_core.zoo.train --algo coresac -optimize``).

rl_zoo3 calls ``HYPERPARAMS_SAMPLER["coresac"](trial, n_actions, n_envs, additional_args)`` and merges the result
over the YAML entry, so only the sampled keys change; everything else (image size, crop, architecture) stays the
paper's. ``HYPERPARAMS_CONVERTER["coresac"]`` turns a stored trial back into kwargs (``--trial-id``).
"""

from __future__ import annotations

from typing import Any

import optuna


def sample_coresac_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sample CoReSAC hyperparameters around the paper's values (appendix A).

    :param trial: the Optuna trial.
    :param n_actions: action dimensions (unused: the target entropy stays ``-n_actions``).
    :param n_envs: number of envs (unused).
    :param additional_args: rl_zoo3's extra arguments (unused).
    :return: CoReSAC constructor kwargs.
    """
    del n_actions, n_envs, additional_args
    params = {
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 0.001, 0.05, log=True),
        # learning_rate is the world model's (encoder, RSSM, heads); the SAC heads have their own.
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 1e-3, log=True),
        "critic_learning_rate": trial.suggest_float("critic_learning_rate", 3e-4, 3e-3, log=True),
        "actor_learning_rate": trial.suggest_float("actor_learning_rate", 3e-4, 3e-3, log=True),
        "tau": trial.suggest_float("tau", 0.001, 0.02, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [8, 16, 32, 64]),
        "sequence_length": trial.suggest_categorical("sequence_length", [8, 16, 32]),
        "update_ratio": trial.suggest_categorical("update_ratio", [0.25, 0.5, 1.0]),
        "kl_coef": trial.suggest_float("kl_coef", 1e-3, 1e-1, log=True),
        "free_nats": trial.suggest_categorical("free_nats", [0.0, 1.0]),
    }
    return convert_coresac_params(params)


def convert_coresac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """Turn sampled (or stored) trial parameters into CoReSAC kwargs.

    :param sampled_params: the trial's ``params``.
    :return: constructor kwargs (``one_minus_gamma`` becomes ``gamma``).
    """
    params = dict(sampled_params)
    if "one_minus_gamma" in params:
        params["gamma"] = 1 - params.pop("one_minus_gamma")
    return params
