"""SAC+RAD: SB3's SAC on CoRe's pixel encoder, with a random crop of every sampled batch (Laskin et al. 2020).

The CoRe paper's SAC+RAD rows come from the Distracting Control Suite paper, which ran RAD's crop on SAC. This is
that baseline on this package's own parts: :class:`~sb3_core.extractor.PixelEncoder` (the conv stack CoReSAC uses),
SB3's SAC update unchanged, and the crop done where SB3 samples, in :class:`RandomCropReplayBuffer`:

* training: each sampled observation and next observation gets its own random ``crop_size`` window (RAD's
  ``random_crop`` of ``obses`` and ``next_obses``);
* acting and evaluation: the encoder takes the centre window of a full frame (RAD's ``center_crop_image``);
* the actor shares the critic's convolutions and sees them detached (SAC-AE, CURL and RAD tie the conv weights and
  train them with the critic loss only); its fully connected layer and LayerNorm are its own.

Frames are stacked outside, as for SB3's SAC (``frame_stack: 3`` in the zoo configs, or ``VecFrameStack``).

    from stable_baselines3.common.vec_env import VecFrameStack
    model = RADSAC("CnnPolicy", VecFrameStack(vec_env, 3), crop_size=84).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import ReplayBufferSamples, Schedule
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.sac.policies import SACPolicy

from sb3_core.allocator import keep_freed_memory
from sb3_core.augmentation import center_crop, check_crop_size, random_sequence_crop
from sb3_core.extractor import PixelEncoder
from sb3_core.model_file import CheckedLoad

#: RAD's crop for DMC (its ``scripts/run.sh``): 100x100 frames, 84x84 windows.
RAD_CROP_SIZE = 84


def random_batch_crop(images: th.Tensor, size: int) -> th.Tensor:
    """One random ``size x size`` window per image: ``(B, C, H, W) -> (B, C, size, size)``.

    CoReSAC's sequence crop with sequences of one step, so both algorithms crop with the same code.
    """
    return random_sequence_crop(images[:, None], size)[:, 0]


class RandomCropReplayBuffer(ReplayBuffer):
    """SB3's replay buffer whose samples are randomly cropped: observations and next observations independently.

    Full frames are stored, so every sample of a frame sees a different window.

    :param crop_size: side of the square window.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        crop_size: int = RAD_CROP_SIZE,
    ):
        if not (isinstance(observation_space, spaces.Box) and is_image_space(observation_space, check_channels=False)):
            raise ValueError(f"RandomCropReplayBuffer crops images; got observation space {observation_space}")
        check_crop_size(crop_size, *observation_space.shape[-2:])
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device,
            n_envs,
            optimize_memory_usage,
            handle_timeout_termination,
        )
        self.crop_size = crop_size

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        return samples._replace(
            observations=random_batch_crop(samples.observations, self.crop_size),
            next_observations=random_batch_crop(samples.next_observations, self.crop_size),
        )


class RADEncoder(BaseFeaturesExtractor):
    """CoRe's :class:`~sb3_core.extractor.PixelEncoder` with RAD's ``tanh`` output, on crops.

    A full frame (acting) is centre-cropped; a ``crop_size`` input (a training batch from
    :class:`RandomCropReplayBuffer`) is used as it is.

    :param observation_space: the (stacked) image space, channels first.
    :param crop_size: side of the window the convolutions see.
    :param features_dim: output width (50, as CoRe, CURL and RAD).
    :param channels: filters per conv layer (32).
    :param strides: stride of each 3x3 conv (``[2, 1, 1, 1]``).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        crop_size: int = RAD_CROP_SIZE,
        features_dim: int = 50,
        channels: int = 32,
        strides: Sequence[int] = (2, 1, 1, 1),
    ):
        super().__init__(observation_space, features_dim)
        in_channels, height, width = observation_space.shape
        check_crop_size(crop_size, height, width)
        self.crop_size = crop_size
        self.encoder = PixelEncoder(
            in_channels, crop_size, channels=channels, strides=strides, feature_dim=features_dim
        )
        #: Set by :meth:`share_convs_of`: this encoder's convolutions belong to another and get no gradient here.
        self.convs_detached = False

    def share_convs_of(self, other: RADEncoder) -> None:
        """Use ``other``'s convolutions (the same module), detached: the actor's view of the critic's encoder."""
        self.encoder.convs = other.encoder.convs
        self.convs_detached = True

    def forward(self, observations: th.Tensor) -> th.Tensor:
        side = observations.shape[-1]
        if side != self.crop_size:
            observations = center_crop(observations, self.crop_size)
        images = observations.contiguous(memory_format=self.encoder.memory_format)
        with th.set_grad_enabled(th.is_grad_enabled() and not self.convs_detached):
            hidden = self.encoder.convs(images)
        hidden = hidden.permute(0, 2, 3, 1).flatten(1)  # a view of channels-last activations, as PixelEncoder
        return th.tanh(self.encoder.head(hidden))


class RADSACPolicy(SACPolicy):
    """SB3's ``SACPolicy`` with a :class:`RADEncoder` for actor and critic, the actor's convolutions the critic's.

    The critic's optimizer trains the convolutions; the actor's trains the actor's own layers only.

    :param net_arch: actor and critic widths, a list for both or ``dict(pi=[...], qf=[...])`` (RAD's [1024, 1024]).
    :param kwargs: any other ``SACPolicy`` argument (the features extractor is a :class:`RADEncoder` unless given).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: Sequence[int] | dict[str, list[int]] = (1024, 1024),
        **kwargs: Any,
    ):
        kwargs.setdefault("features_extractor_class", RADEncoder)
        kwargs["share_features_extractor"] = False  # the conv sharing is done here, detached, not SB3's way
        arch = net_arch if isinstance(net_arch, dict) else list(net_arch)
        super().__init__(observation_space, action_space, lr_schedule, net_arch=arch, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        self.critic = self.make_critic(features_extractor=None)
        self.actor = self.make_actor(features_extractor=None)
        critic_encoder, actor_encoder = self.critic.features_extractor, self.actor.features_extractor
        if not (isinstance(critic_encoder, RADEncoder) and isinstance(actor_encoder, RADEncoder)):
            raise TypeError(f"RADSACPolicy needs a RADEncoder features extractor, got {type(critic_encoder).__name__}")
        actor_encoder.share_convs_of(critic_encoder)
        critic_param_ids = {id(p) for p in self.critic.parameters()}
        actor_params = [p for p in self.actor.parameters() if id(p) not in critic_param_ids]
        # Every torch optimizer takes lr; the Optimizer base class SB3 types optimizer_class with does not (SB3's own
        # policies ignore the same error).
        self.actor.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            actor_params, lr=lr_schedule(1), **self.optimizer_kwargs
        )
        self.critic.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.critic.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )
        self.critic_target = self.make_critic(features_extractor=None)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.set_training_mode(False)


class RADSAC(CheckedLoad, SAC):
    """SAC+RAD: SB3's SAC on CoRe's conv encoder, every sampled batch randomly cropped.

    Everything but ``crop_size`` is SB3's :class:`~stable_baselines3.SAC` (its arguments are passed through); the
    defaults below are RAD's for DMC (``scripts/run.sh`` and ``train.py`` of the RAD code), where SB3 can express
    them. Where it cannot, SB3's update is kept:

    * one ``tau`` for the whole target critic (RAD: 0.01 for the Q heads, 0.05 for the encoder);
    * the actor and alpha step at every update (RAD: every second; alpha at lr 1e-4, Adam betas (0.5, 0.999));
      SB3 steps alpha at ``learning_rate``;
    * LayerNorm without affine parameters (CoRe's encoder; RAD's has them);
    * SB3's actor: log-std clamped to [-20, 2] (RAD squashes it into [-10, 2]).

    :param policy: ``"CnnPolicy"`` (image observations, stacked outside).
    :param env: the environment (``None`` only when loading).
    :param crop_size: side of the random training window and of the centre window when acting (RAD: 84 of 100).
    :param learning_rate: lr of actor, critic (with the encoder) and alpha (RAD: 1e-3 for all three networks).
    :param buffer_size: replay capacity (RAD: 100,000).
    :param learning_starts: uniform random steps before training (RAD: 1000).
    :param batch_size: transitions per update (RAD: 128).
    :param tau: Polyak coefficient of the target critic (RAD's critic tau, 0.01).
    :param train_freq: collect this many steps between updates (RAD: 1).
    :param gradient_steps: updates per collection (RAD: 1).
    :param ent_coef: ``"auto_0.1"``: learned, from RAD's initial temperature 0.1.
    :param target_update_interval: Polyak update every this many updates (RAD: 2).
    :param policy_kwargs: :class:`RADSACPolicy` kwargs (``net_arch``: RAD's [1024, 1024]).
    :param replay_buffer_kwargs: extra :class:`RandomCropReplayBuffer` kwargs (``crop_size`` is filled in).
    :param kwargs: any other :class:`~stable_baselines3.SAC` argument.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"CnnPolicy": RADSACPolicy}
    policy: RADSACPolicy

    def __init__(
        self,
        policy: str | type[RADSACPolicy],
        env: Any,
        crop_size: int = RAD_CROP_SIZE,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 100_000,
        learning_starts: int = 1000,
        batch_size: int = 128,
        tau: float = 0.01,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        ent_coef: str | float = "auto_0.1",
        target_update_interval: int = 2,
        policy_kwargs: dict[str, Any] | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ):
        if replay_buffer_class is not None and not issubclass(replay_buffer_class, RandomCropReplayBuffer):
            raise TypeError("RADSAC crops its samples: replay_buffer_class must subclass RandomCropReplayBuffer")
        if isinstance(policy, str) and policy not in self.policy_aliases:
            raise ValueError(
                f"RADSAC has no policy {policy!r}: it learns from images, use 'CnnPolicy' (frames stacked outside)"
            )
        policy_kwargs = dict(policy_kwargs or {})
        extractor_kwargs = dict(policy_kwargs.get("features_extractor_kwargs") or {})
        extractor_kwargs["crop_size"] = crop_size
        policy_kwargs["features_extractor_kwargs"] = extractor_kwargs
        self.crop_size = crop_size
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            policy_kwargs=policy_kwargs,
            replay_buffer_class=replay_buffer_class or RandomCropReplayBuffer,
            replay_buffer_kwargs={**(replay_buffer_kwargs or {}), "crop_size": crop_size},
            _init_setup_model=_init_setup_model,
            **kwargs,
        )

    def _setup_model(self) -> None:
        if self.device.type == "cpu":
            keep_freed_memory()  # updates reuse their large buffers instead of page-faulting them in (allocator.py)
        super()._setup_model()
