"""The Optuna sampler for CoReSAC returns constructor kwargs rl_zoo3 can pass on."""

from __future__ import annotations

import optuna
import pytest

from sb3_core.zoo.hyperparams import algorithm_class, check_hyperparams
from sb3_core.zoo.hyperparams_opt import convert_coresac_params, sample_coresac_params


def test_sampled_params_are_valid_coresac_kwargs():
    pytest.importorskip("sb3_core.core_sac")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(5):
        params = sample_coresac_params(study.ask(), n_actions=1, n_envs=1, additional_args={})
        check_hyperparams(params, algorithm_class("coresac"), where="sampled")
        assert 0.95 <= params["gamma"] < 1.0 and "one_minus_gamma" not in params


def test_converter_turns_a_stored_trial_back_into_kwargs():
    assert convert_coresac_params({"one_minus_gamma": 0.01, "batch_size": 16}) == {"gamma": 0.99, "batch_size": 16}


def test_train_registers_the_sampler():
    import rl_zoo3.hyperparams_opt

    from sb3_core.zoo import cli

    cli.register_algorithms()
    assert rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER["coresac"] is sample_coresac_params
