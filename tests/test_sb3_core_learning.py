"""Slow: CoReSAC learns a pixel task that needs memory (run with ``-m slow``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from pixel_toy_envs import CuePixelEnv, tiny_kwargs
from sb3_core import CoReSAC

EPISODE_LENGTH = 32
CUE_STEPS = 4  # the cue is visible for the first 4 of 32 steps; the other 28 rewards need memory


def random_return(episodes: int = 50) -> float:
    env = CuePixelEnv(episode_length=EPISODE_LENGTH, cue_steps=CUE_STEPS)
    env.action_space.seed(0)
    returns = []
    for episode in range(episodes):
        env.reset(seed=episode)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total, done = total + reward, terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.slow
@pytest.mark.parametrize(
    "critic_model_update,mixed_precision", [("sequential", "no"), ("sequential", "auto"), ("joint", "no")]
)
def test_coresac_learns_a_memory_cue_task(critic_model_update: str, mixed_precision: str) -> None:
    """``auto`` is bf16 where the CPU has native bf16 (it then measures bf16 learning), else fp32 again."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        # Whole-episode sequences, so every training window contains the cue.
        model = CoReSAC(
            "CnnPolicy",
            CuePixelEnv(episode_length=EPISODE_LENGTH, cue_steps=CUE_STEPS),
            **tiny_kwargs(
                learning_starts=500,
                batch_size=8,
                sequence_length=EPISODE_LENGTH,
                buffer_size=10_000,
                critic_model_update=critic_model_update,
                mixed_precision=mixed_precision,
            ),
        )
        model.learn(2_000)
        eval_env = Monitor(CuePixelEnv(episode_length=EPISODE_LENGTH, cue_steps=CUE_STEPS))
        mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=20, deterministic=True)
    finally:
        th.set_num_threads(threads)
    baseline = random_return()
    print(
        f"CoReSAC ({critic_model_update}, encoder {model.encoder_precision}) after 2000 steps: "
        f"{mean_return:.1f} / {EPISODE_LENGTH}; "
        f"uniform random policy: {baseline:.1f}"
    )
    assert abs(baseline) < 3.0
    assert mean_return > 16.0  # half the best possible return; the random policy earns about 0
