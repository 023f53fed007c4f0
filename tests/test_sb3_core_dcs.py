"""CoReSAC end to end on a real Distracting Control Suite env, with a tiny configuration."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.logger import KVWriter, Logger

import distracting_envs  # noqa: F401  (registers DCS/*)
from pixel_toy_envs import TINY_DCS_KWARGS, tiny_dcs_policy_kwargs
from sb3_core import CoReSAC

ENV_ID = "DCS/cartpole-swingup-clean-v0"


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class Keys(KVWriter):
    def __init__(self) -> None:
        self.values: dict[str, float] = {}

    def write(self, key_values, key_excluded, step=0) -> None:
        self.values.update({k: v for k, v in key_values.items() if isinstance(v, (int, float))})

    def close(self) -> None:
        pass


def test_short_learn_on_dcs_logs_every_loss(tmp_path) -> None:
    env = gym.make(ENV_ID, **TINY_DCS_KWARGS)
    model = CoReSAC(
        "CnnPolicy",
        env,
        policy_kwargs=tiny_dcs_policy_kwargs(),
        buffer_size=1_000,
        learning_starts=25,
        batch_size=4,
        sequence_length=8,
        seed=0,
        device="cpu",
    )
    keys = Keys()
    model.set_logger(Logger(None, [keys]))
    model.learn(75, log_interval=1)
    assert model.num_timesteps == 75 and model._n_updates == 25  # 0.5 updates per step after the first episode
    losses = ("contrastive_loss", "kl_loss", "reward_loss", "inverse_dynamics_loss", "critic_loss", "actor_loss")
    for name in (*losses, "ent_coef", "inverse_temperature"):
        assert np.isfinite(keys.values[f"train/{name}"]), name
    assert keys.values["rollout/ep_len_mean"] == 25
    # DCS episodes end by time limit: stored as truncations, never as terminations.
    buffer = model.replay_buffer
    assert buffer.truncated[: buffer.pos].sum() == 3 and not buffer.terminated.any()
    model.save(tmp_path / "core_cartpole")
    loaded = CoReSAC.load(tmp_path / "core_cartpole", device="cpu")
    obs, _ = env.reset(seed=0)
    expected, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    env.close()
