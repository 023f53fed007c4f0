"""A tiny pixel env for the rl_zoo3 plumbing tests (fast, no rendering), and a check that it is a valid env.

Subprocess runs import it with ``--gym-packages test_zoo_toy_env`` (``tests/`` on ``PYTHONPATH``).
The validation split has longer episodes, so a test can tell from ``evaluations.npz`` which split was evaluated.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

TOY_ID = "ZooToy/pixel-target-v0"
#: Extra steps per episode on the validation split.
VALIDATION_EXTRA_STEPS = 5

#: The toy's episode length in the zoo tests, and a SAC entry small enough to train in seconds on it.
TOY_EPISODE = 20
TINY_SAC = {
    "n_timesteps": 300,
    "policy": "MlpPolicy",
    "buffer_size": 1000,
    "learning_starts": 100,
    "batch_size": 16,
    "train_freq": 4,
    "policy_kwargs": {"net_arch": [16]},
    "env_kwargs": {"height": 8, "width": 8, "episode_length": TOY_EPISODE},
    "eval_env_kwargs": {"split": "validation"},
    "eval_freq": 100,
    "n_eval_episodes": 2,
}


class ToyPixelEnv(gym.Env):
    """The image's brightness encodes a target in [-1, 1]; the reward is ``1 - |action - target|``.

    :param height: image height (36 is the smallest SB3's NatureCNN accepts).
    :param width: image width.
    :param episode_length: agent steps per episode on the train split (episodes end ``truncated=True``).
    :param split: ``"train"`` or ``"validation"`` (``VALIDATION_EXTRA_STEPS`` longer episodes).
    :param step_sleep: seconds to sleep per step (to make a run slow enough to kill mid-way).
    :param render_mode: ``"rgb_array"`` or ``None``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        height: int = 36,
        width: int = 36,
        episode_length: int = 20,
        split: str = "train",
        step_sleep: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        if split not in ("train", "validation"):
            raise ValueError(f"split must be 'train' or 'validation', got {split!r}")
        self.observation_space = spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.episode_length = episode_length + (VALIDATION_EXTRA_STEPS if split == "validation" else 0)
        self.split = split
        self.step_sleep = step_sleep
        self.render_mode = render_mode
        self._t = 0
        self._target = 0.0

    def _obs(self) -> np.ndarray:
        level = int(round((self._target + 1.0) * 127.5))
        return np.full(self.observation_space.shape, level, dtype=np.uint8)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        self._target = float(self.np_random.uniform(-1.0, 1.0))
        return self._obs(), {}

    def step(self, action):
        if self.step_sleep:
            time.sleep(self.step_sleep)
        reward = 1.0 - abs(float(np.asarray(action).ravel()[0]) - self._target)
        self._t += 1
        self._target = float(self.np_random.uniform(-1.0, 1.0))
        return self._obs(), reward, False, self._t >= self.episode_length, {}

    def render(self):
        if self.render_mode == "rgb_array":
            return np.repeat(np.repeat(self._obs(), 2, axis=0), 2, axis=1)
        return None


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    """One torch thread for a test module (import it there): on a busy 2-core machine two intra-op threads
    spin-wait on each other and make tiny convolutions 100x slower."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


if TOY_ID not in gym.registry:
    gym.register(TOY_ID, entry_point=f"{__name__}:ToyPixelEnv")


def test_toy_env_is_valid_and_split_changes_episode_length():
    from stable_baselines3.common.env_checker import check_env

    check_env(ToyPixelEnv())
    for split, length in (("train", 7), ("validation", 7 + VALIDATION_EXTRA_STEPS)):
        env = gym.make(TOY_ID, episode_length=7, split=split)
        env.reset(seed=0)
        steps, truncated = 0, False
        while not truncated:
            _, _, _, truncated, _ = env.step(env.action_space.sample())
            steps += 1
        assert steps == length
