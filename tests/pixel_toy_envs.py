"""Small synthetic pixel environments and a tiny CoReSAC configuration for the sb3_core tests.

They render in microseconds, so tests exercise CoReSAC without MuJoCo (``TINY_DCS_KWARGS`` sizes the few that
run a real DCS env).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

# Networks small enough that a gradient update takes milliseconds on one CPU core.
TINY_EXTRACTOR = dict(
    crop_size=20,
    feature_dim=16,
    cnn_channels=8,
    deterministic_dim=16,
    stochastic_dim=8,
    obs_mlp_sizes=[32, 32],
    gru_mlp_sizes=[32, 32],
    prior_sizes=[32],
    posterior_sizes=[32],
)
TINY_POLICY = dict(
    net_arch=[32, 32],
    decoder_sizes=[32],
    reward_sizes=[32],
    inverse_dynamics_sizes=[32],
    features_extractor_kwargs=TINY_EXTRACTOR,
)
# A real DCS env at test size, for the tests that run one: 64x64 renders, 25 agent steps per episode (200 physics
# steps at action repeat 8).
TINY_DCS_KWARGS = dict(
    height=64, width=64, render_height=64, render_width=64, render_quality="fast", episode_length=200
)


def tiny_dcs_policy_kwargs() -> dict[str, Any]:
    """The tiny policy with a crop that fits :data:`TINY_DCS_KWARGS`' frames (a new dict: SB3 writes into it)."""
    return dict(TINY_POLICY, features_extractor_kwargs=dict(TINY_EXTRACTOR, crop_size=56))


def tiny_kwargs(**overrides: Any) -> dict[str, Any]:
    """CoReSAC keyword arguments for fast tests: tiny networks, short sequences, small buffer."""
    kwargs: dict[str, Any] = dict(
        policy_kwargs={key: (dict(value) if isinstance(value, dict) else value) for key, value in TINY_POLICY.items()},
        buffer_size=2_000,
        learning_starts=40,
        batch_size=4,
        sequence_length=8,
        seed=0,
        device="cpu",
    )
    kwargs.update(overrides)
    return kwargs


class CuePixelEnv(gym.Env):
    """A bright square on the left or the right of a noisy 24x24 frame; reward ``+a`` on the right, ``-a`` on the left.

    The side is drawn at reset and flips with probability ``flip_prob`` per step. With ``cue_steps=k`` the square
    is only shown during the first ``k`` steps of an episode (and never flips), so acting well needs memory.
    A uniform random policy earns 0 in expectation; the best policy earns ``episode_length``.

    :param episode_length: steps before truncation.
    :param flip_prob: per-step probability that the side flips (only when the cue is always visible).
    :param cue_steps: show the cue only for this many steps (``None``: always).
    :param size: frame side.
    :param terminate_at: end the episode with ``terminated=True`` at this step instead of truncating (for buffer
        tests); ``None`` never terminates.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        episode_length: int = 32,
        flip_prob: float = 0.1,
        cue_steps: int | None = None,
        size: int = 24,
        terminate_at: int | None = None,
        render_mode: str | None = None,
    ):
        self.episode_length, self.flip_prob, self.cue_steps, self.size = episode_length, flip_prob, cue_steps, size
        self.terminate_at = terminate_at
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0, 255, (size, size, 3), dtype=np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._side = 1
        self._t = 0

    def _frame(self) -> np.ndarray:
        frame = self.np_random.integers(0, 40, (self.size, self.size, 3), dtype=np.uint8)
        if self.cue_steps is None or self._t < self.cue_steps:
            half = self.size // 2
            col = half + 2 if self._side > 0 else 2
            frame[half - 4 : half + 4, col : col + 8, :] = 255
        return frame

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._t = 0
        self._side = 1 if self.np_random.random() < 0.5 else -1
        return self._frame(), {}

    def step(self, action: np.ndarray):
        reward = float(np.clip(action, -1, 1)[0]) * self._side
        self._t += 1
        if self.cue_steps is None and self.np_random.random() < self.flip_prob:
            self._side = -self._side
        terminated = self.terminate_at is not None and self._t >= self.terminate_at
        truncated = not terminated and self._t >= self.episode_length
        return self._frame(), reward, terminated, truncated, {}

    def render(self) -> np.ndarray:
        return self._frame()


class CueDictEnv(CuePixelEnv):
    """:class:`CuePixelEnv` with a Dict observation: the image plus a 3-d proprioceptive vector."""

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (self.size, self.size, 3), dtype=np.uint8),
                "proprio": spaces.Box(-np.inf, np.inf, (3,), dtype=np.float32),
            }
        )

    def _obs(self, frame: np.ndarray) -> dict[str, np.ndarray]:
        proprio = np.array([self._t / self.episode_length, 0.0, 1.0], dtype=np.float32)
        return {"image": frame, "proprio": proprio}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        frame, info = super().reset(seed=seed, options=options)
        return self._obs(frame), info

    def step(self, action: np.ndarray):
        frame, reward, terminated, truncated, info = super().step(action)
        return self._obs(frame), reward, terminated, truncated, info
