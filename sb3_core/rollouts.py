"""Acting with the RSSM's recurrent state inside SB3's off-policy loop: the three hooks CoReSAC overrides.

Each env carries a rollout latent ``(h, s, previous action)``; every step filters it with the newest observation
before acting, during warm-up too, and resets it where an episode ended. Mixed into :class:`sb3_core.CoReSAC`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import MaybeCallback, RolloutReturn, TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.vec_env import VecEnv

from sb3_core.buffers import SequenceReplayBuffer
from sb3_core.policies import CoReSACPolicy, RolloutState


class RecurrentRollouts(OffPolicyAlgorithm):
    """SB3's rollout collection with a per-env recurrent latent, and episodic ``train_freq`` with several envs.

    A mixin: :class:`sb3_core.CoReSAC` puts it before ``SAC`` in its bases.
    """

    policy: CoReSACPolicy
    replay_buffer: SequenceReplayBuffer
    _last_latent: RolloutState | None
    _last_episode_starts: np.ndarray

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, Any]:
        envs_reset = reset_num_timesteps or self._last_obs is None
        if envs_reset and self.replay_buffer is not None:
            # The envs restart: close the stored episodes so no sequence joins them to the new ones.
            self.replay_buffer.truncate_last_steps()
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        assert self.env is not None
        n_envs = self.env.num_envs
        if envs_reset or self._last_latent is None or self._last_latent[0].shape[0] != n_envs:
            self._last_latent = self.policy.initial_state(n_envs)
            self._last_episode_starts = np.ones(n_envs, dtype=bool)
        return result

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """Filter the rollout latent with the newest observation, then act (uniformly during warm-up).

        The latent is filtered during warm-up too, so it is valid when the policy takes over; envs whose last step
        ended an episode are reset to the zero state first.
        """
        assert self._last_obs is not None and self._last_latent is not None, "call learn(), which runs _setup_learn"
        obs_tensor, _ = self.policy.obs_to_tensor(self._last_obs)
        starts = th.as_tensor(np.asarray(self._last_episode_starts, dtype=np.float32), device=self.device)
        with th.no_grad():
            latent, (deter, stoch) = self.policy.features_extractor.filter_step(obs_tensor, self._last_latent, starts)
            if self.num_timesteps < learning_starts:
                scaled_action = self.policy.scale_action(np.array([self.action_space.sample() for _ in range(n_envs)]))
            else:
                scaled_action = self.actor(latent).cpu().numpy()
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        scaled_action = scaled_action.astype(np.float32)
        self._last_latent = (deter, stoch, th.as_tensor(scaled_action, device=self.device))
        return self.policy.unscale_action(scaled_action), scaled_action

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: ReplayBuffer,
        action_noise: ActionNoise | None = None,
        learning_starts: int = 0,
        log_interval: int | None = None,
    ) -> RolloutReturn:
        """SB3's rollout collection, plus episodic ``train_freq`` with several envs (SB3 asserts a single env there).

        With ``n`` envs and ``(k, "episode")``, steps are collected one vectorised step at a time until ``k * n``
        episodes have ended: one episode per env per training phase when the envs run in lock-step (DCS, door).
        """
        if env.num_envs == 1 or train_freq.unit != TrainFrequencyUnit.EPISODE:
            return super().collect_rollouts(
                env, callback, train_freq, replay_buffer, action_noise, learning_starts, log_interval
            )
        one_step = TrainFreq(1, TrainFrequencyUnit.STEP)
        steps = episodes = 0
        while episodes < train_freq.frequency * env.num_envs:
            rollout = super().collect_rollouts(
                env, callback, one_step, replay_buffer, action_noise, learning_starts, log_interval
            )
            steps += rollout.episode_timesteps
            episodes += rollout.n_episodes
            if not rollout.continue_training:
                return RolloutReturn(steps, episodes, continue_training=False)
        return RolloutReturn(steps, episodes, continue_training=True)

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        # new_obs of a done env is already the next episode's first observation (VecEnv autoreset).
        self._last_episode_starts = np.asarray(dones, dtype=bool).copy()
