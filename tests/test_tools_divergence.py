"""A run whose losses become non-finite stops there with one line, and keeps its last good checkpoint."""

from __future__ import annotations

import math

import pytest

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import train
from train_runs import NAME, TINY, toy_argv, write_conf


@pytest.mark.parametrize(
    "algo, params",
    [
        ("sac", ["learning_rate:1.0e8"]),
        ("coresac", ["learning_rate:1.0e6", "critic_learning_rate:1.0e6", "actor_learning_rate:1.0e6"]),
    ],
)
def test_a_diverging_run_stops_with_one_line_and_keeps_its_checkpoints(algo, params, tmp_path, capsys):
    conf = write_conf(tmp_path, {**TINY[algo], "n_timesteps": 2000})
    with pytest.raises(SystemExit) as exc:
        train.main(
            [
                *toy_argv(algo, tmp_path / "logs", "-conf", str(conf)),
                "--seed",
                "0",
                "--save-freq",
                "100",
                "--eval-freq",
                "-1",
                "-params",
                *params,
            ]
        )
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "training diverged" in err[0] and "agent step" in err[0], err
    run = tmp_path / "logs" / algo / f"{NAME}_1"
    assert (run / "rl_model_100_steps.zip").is_file()  # the checkpoint before the updates went wrong
    assert not (run / f"{NAME}.zip").exists()  # nothing diverged saved as the final model


def test_coresac_names_the_first_non_finite_loss_and_its_update():
    import torch as th

    from pixel_toy_envs import CuePixelEnv, tiny_kwargs
    from sb3_core import CoReSAC, TrainingDivergedError

    model = CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(buffer_size=200))
    model.learn(60)
    with th.no_grad():
        model.policy.reward_head[-1].bias.fill_(math.inf)  # every reward prediction, so the reward loss, is infinite
    updates = model._n_updates
    with pytest.raises(TrainingDivergedError, match=rf"train/reward_loss is inf at update {updates + 1} "):
        model.train(gradient_steps=2, batch_size=4)
