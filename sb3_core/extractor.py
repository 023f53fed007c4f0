"""CoRe's observation encoder and RSSM as an SB3 ``BaseFeaturesExtractor``.

``CoReFeaturesExtractor`` is what ``policy_kwargs=dict(features_extractor_class=..., features_extractor_kwargs=...)``
selects: pixel encoder (with the optional gating network), then the RSSM. It is stateful over a sequence, so
besides SB3's stateless ``forward`` (one filtering step from the zero state) it offers :meth:`encode`,
:meth:`filter_step` (acting) and :meth:`observe_sequence` (training).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_core.augmentation import center_crop, check_crop_size
from sb3_core.layers import mlp, orthogonal_init
from sb3_core.rssm import RSSM, RSSMSequence


class Encoded(NamedTuple):
    """Encoder outputs: ``features`` x_t (the contrastive target) and ``embed`` = ObsMLP([x_t, vector_t])."""

    features: th.Tensor
    embed: th.Tensor


class GatingNetwork(nn.Module):
    """Per-pixel sigmoid mask (paper table 4, optional): CNN [16, 5x5, 1] x 3, [1, 1x1, 1], sigmoid.

    The authors' code also applies ELU after the 1x1 conv, which bounds the mask below by sigmoid(-1) = 0.27; this
    follows the paper (sigmoid of the 1x1 conv), so the mask spans (0, 1).
    """

    def __init__(self, in_channels: int, channels: int = 16):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, channels, 5, padding=2),
            nn.ELU(),
            nn.Conv2d(channels, channels, 5, padding=2),
            nn.ELU(),
            nn.Conv2d(channels, channels, 5, padding=2),
            nn.ELU(),
            nn.Conv2d(channels, 1, 1),
        )

    def forward(self, images: th.Tensor) -> th.Tensor:
        return th.sigmoid(self.net(images))


class PixelEncoder(nn.Module):
    """CNN [32, 3x3, 2], [32, 3x3, 1] x 3, fully connected 50, LayerNorm (no affine), ReLU inside (paper table 4).

    Runs channels-last (NHWC) by default: oneDNN's CPU kernels for these small convolutions are faster in NHWC
    (``benchmarks/update_throughput.py --nchw`` measures both), and flattening the NHWC activations for the linear
    layer is a view.

    :param in_channels: image channels.
    :param crop_size: side of the (square) input.
    :param channels: filters per conv layer.
    :param strides: stride of each 3x3 conv; ``[2, 1, 1, 1]`` for 84x84 (paper), ``[2, 2, 1, 1, 1]`` for the
        paper's 128x128 Robosuite crops.
    :param feature_dim: output width (50).
    :param gating: prepend a :class:`GatingNetwork`.
    :param channels_last: run the convolutions in NHWC (default) rather than NCHW (kept for comparison).
    """

    def __init__(
        self,
        in_channels: int,
        crop_size: int,
        channels: int = 32,
        strides: Sequence[int] = (2, 1, 1, 1),
        feature_dim: int = 50,
        gating: bool = False,
        channels_last: bool = True,
    ):
        super().__init__()
        strides = list(strides)
        self.in_channels = in_channels
        self.gate = GatingNetwork(in_channels) if gating else None
        layers: list[nn.Module] = []
        width, side = in_channels, crop_size
        for stride in strides:
            # In-place ReLU: a conv's backward needs its input, not its output, so this saves one large activation
            # buffer per layer (on CPU, fewer page faults from fresh allocations).
            layers += [nn.Conv2d(width, channels, 3, stride=stride), nn.ReLU(inplace=True)]
            width, side = channels, (side - 3) // stride + 1
            if side < 1:
                raise ValueError(f"crop_size={crop_size} is too small for {len(strides)} conv layers {strides}")
        self.convs = nn.Sequential(*layers)
        self.conv_output_shape = (channels, side, side)
        self.head = nn.Sequential(
            nn.Linear(channels * side * side, feature_dim), nn.LayerNorm(feature_dim, elementwise_affine=False)
        )
        self.apply(orthogonal_init)
        self.memory_format = th.channels_last if channels_last else th.contiguous_format
        # Module.to takes memory_format alone at runtime; torch's overloads do not list that call.
        self.to(memory_format=self.memory_format)  # type: ignore[call-overload]

    def forward(self, images: th.Tensor) -> th.Tensor:
        """:param images: ``(B, C, S, S)`` floats in [0, 1]. :return: ``(B, feature_dim)``."""
        images = images.contiguous(memory_format=self.memory_format)
        if self.gate is not None:
            images = images * self.gate(images)
        hidden = self.convs(images)
        # The linear layer reads (H, W, C) order: a free view of channels-last activations.
        hidden = hidden.permute(0, 2, 3, 1).flatten(1)
        return self.head(hidden)


class CoReFeaturesExtractor(BaseFeaturesExtractor):
    """Encoder + RSSM; ``features_dim`` is the latent ``[s, h]`` width (64 + 200).

    Observations are an image ``Box`` (channels first, as SB3's ``VecTransposeImage`` delivers them) or a ``Dict``
    with exactly one image and any number of vectors. The vectors (concatenated in key order) go through their own
    MLP ([200, 200, 200], ELU, as the authors' ``other_obs_model``), whose output is concatenated to the image
    features: the observation features ``x_t`` that ObsMLP embeds, that the contrastive loss targets and that the
    decoder predicts. ``vector_encoder_sizes=[]`` instead appends the raw vectors to ObsMLP's input only (not part
    of ``x_t``).

    :param observation_space: the (channels-first) observation space.
    :param action_dim: action dimension (set by the policy).
    :param crop_size: side of the square crop the encoder sees: random during training (the same for every step
        of a sequence), centred when acting. 84 as in the paper, which crops 100x100 renders; the authors' code
        crops 256x256 renders, which is reachable by rendering at 256.
    :param feature_dim: encoder output width (50).
    :param cnn_channels: filters per conv layer (32).
    :param cnn_strides: conv strides, see :class:`PixelEncoder`.
    :param gating: use the optional gating network (masks via :meth:`gating_masks`).
    :param deterministic_dim: GRU state (200).
    :param stochastic_dim: Gaussian state (64).
    :param obs_mlp_sizes: ObsMLP ([256, 256]).
    :param gru_mlp_sizes: GRU_MLP ([400, 400]).
    :param prior_sizes: PriorMLP ([400, 400, 400]).
    :param posterior_sizes: PosteriorMLP ([400, 400]).
    :param gaussian_head: ``"layernorm"`` (authors' code, default) or ``"softplus"``, see
        :class:`sb3_core.rssm.GaussianHead`.
    :param min_std: minimum std of the softplus head.
    :param layer_norm_gru: LayerNorm GRU cell (authors' code, default) or ``torch.nn.GRUCell``.
    :param channels_last: NHWC convolutions (default; faster on CPU) or NCHW.
    :param vector_encoder_sizes: widths of the vector MLP (the authors' [200, 200, 200]; ``[]``: no MLP, raw vectors
        into ObsMLP only).
    :param propagate_mean_when_deterministic: with ``deterministic=True`` acting, feed the GRU the posterior mean
        instead of a sample. Off by default: the authors' evaluation (``propagate_deterministic: false``) only makes
        the action deterministic and keeps filtering with posterior samples, the inputs the GRU saw in training.
    """

    def __init__(
        self,
        observation_space: gym.Space,
        action_dim: int = 1,
        crop_size: int = 84,
        feature_dim: int = 50,
        cnn_channels: int = 32,
        cnn_strides: Sequence[int] = (2, 1, 1, 1),
        gating: bool = False,
        deterministic_dim: int = 200,
        stochastic_dim: int = 64,
        obs_mlp_sizes: Sequence[int] = (256, 256),
        gru_mlp_sizes: Sequence[int] = (400, 400),
        prior_sizes: Sequence[int] = (400, 400, 400),
        posterior_sizes: Sequence[int] = (400, 400),
        gaussian_head: str = "layernorm",
        min_std: float = 0.1,
        layer_norm_gru: bool = True,
        channels_last: bool = True,
        vector_encoder_sizes: Sequence[int] = (200, 200, 200),
        propagate_mean_when_deterministic: bool = False,
    ):
        super().__init__(observation_space, features_dim=stochastic_dim + deterministic_dim)
        self.image_key, image_space, vector_spaces = _split_observation_space(observation_space)
        self.vector_keys = list(vector_spaces)
        channels, height, width = image_space.shape
        check_crop_size(crop_size, height, width)
        self.crop_size = crop_size
        vector_dim = sum(int(np.prod(space.shape)) for space in vector_spaces.values())
        self.encoder = PixelEncoder(channels, crop_size, cnn_channels, cnn_strides, feature_dim, gating, channels_last)
        self.propagate_mean_when_deterministic = propagate_mean_when_deterministic
        sizes = list(vector_encoder_sizes)
        # The authors' other_obs_model: ELU after every layer, the last included.
        self.vector_encoder = (
            mlp(vector_dim, sizes[:-1], sizes[-1], output_activation=nn.ELU) if sizes and vector_dim else None
        )
        encoded_vector_dim = sizes[-1] if self.vector_encoder is not None else 0
        #: Width of the observation features x_t (the contrastive target): image features plus encoded vectors.
        self.feature_dim = feature_dim + encoded_vector_dim
        raw_vector_dim = vector_dim if self.vector_encoder is None else 0
        self.rssm = RSSM(
            self.feature_dim + raw_vector_dim,
            action_dim,
            deterministic_dim,
            stochastic_dim,
            obs_mlp_sizes,
            gru_mlp_sizes,
            prior_sizes,
            posterior_sizes,
            gaussian_head,
            min_std,
            layer_norm_gru,
        )
        self.rssm.apply(orthogonal_init)
        if self.vector_encoder is not None:
            self.vector_encoder.apply(orthogonal_init)

    # ------------------------------------------------------------------------------------------ inputs
    def images(self, observations: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """The uint8 image part of the observations."""
        if isinstance(observations, dict):
            assert self.image_key is not None, "a Dict observation space has an image key"
            return observations[self.image_key]
        return observations

    def vectors(self, observations: th.Tensor | dict[str, th.Tensor], batch_shape: tuple[int, ...]) -> th.Tensor | None:
        """The vector parts, flattened and concatenated, shaped ``(*batch_shape, D)``; ``None`` without any."""
        if not self.vector_keys:
            return None
        assert isinstance(observations, dict), "vector keys come from a Dict observation space"
        parts = [observations[key].float().reshape(*batch_shape, -1) for key in self.vector_keys]
        return th.cat(parts, dim=-1)

    # ------------------------------------------------------------------------------------------ encoder
    def encode(self, images: th.Tensor, vectors: th.Tensor | None = None) -> Encoded:
        """Encode already cropped images.

        :param images: ``(B, C, S, S)`` uint8 (or float in [0, 1]) crops.
        :param vectors: ``(B, D)`` proprioceptive vectors, or ``None``.
        """
        pixels = images.float() / 255.0 if images.dtype == th.uint8 else images.float()
        features = self.observation_features(self.encoder(pixels).float(), vectors)
        return Encoded(features, self.embed(features, vectors))

    def observation_features(self, image_features: th.Tensor, vectors: th.Tensor | None) -> th.Tensor:
        """``x_t``: the image features, with the encoded vectors appended when there is a vector encoder."""
        if self.vector_encoder is None or vectors is None:
            return image_features
        return th.cat([image_features, self.vector_encoder(vectors)], dim=-1)

    def embed(self, features: th.Tensor, vectors: th.Tensor | None) -> th.Tensor:
        """ObsMLP on the observation features (raw vectors appended when there is no vector encoder)."""
        inputs = features if self.vector_encoder is not None or vectors is None else th.cat([features, vectors], -1)
        return self.rssm.obs_mlp(inputs)

    def gating_masks(self, observations: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """Gating masks ``(B, S, S)`` in (0, 1) for the centre crops of ``observations`` (for pictures)."""
        if self.encoder.gate is None:
            raise RuntimeError("this extractor has no gating network: pass features_extractor_kwargs=dict(gating=True)")
        pixels = center_crop(self.images(observations), self.crop_size).float() / 255.0
        return self.encoder.gate(pixels)[:, 0]

    # ------------------------------------------------------------------------------------------ filtering
    @staticmethod
    def latent(deter: th.Tensor, posterior_mean: th.Tensor) -> th.Tensor:
        """The latent SAC sees: ``[posterior mean, h]`` (the authors' ``sac_deterministic_state``)."""
        return th.cat([posterior_mean, deter], dim=-1)

    def filter_step(
        self,
        observations: th.Tensor | dict[str, th.Tensor],
        state: tuple[th.Tensor, th.Tensor, th.Tensor],
        episode_start: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
        """One acting step: centre crop, encode, filter; envs that start an episode take the first-step rule
        (``h = 0``, no GRU step).

        :param observations: a batch of ``B`` channels-first observations.
        :param state: ``(h, s, previous scaled action)``, each ``(B, ·)``.
        :param episode_start: ``(B,)`` 1 where the observation is the first of an episode.
        :param deterministic: deterministic acting; propagates the posterior mean only with
            ``propagate_mean_when_deterministic`` (otherwise a posterior sample, as in training).
        :return: the SAC latent ``(B, features_dim)`` and the new ``(h, s)``.
        """
        sample = not (deterministic and self.propagate_mean_when_deterministic)
        return self._filter(observations, state, episode_start, sample)

    def _filter(
        self,
        observations: th.Tensor | dict[str, th.Tensor],
        state: tuple[th.Tensor, th.Tensor, th.Tensor],
        episode_start: th.Tensor,
        sample: bool,
    ) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
        """Centre crop, encode, one RSSM step; ``sample`` propagates a posterior sample, else its mean."""
        deter, stoch, prev_action = state
        images = center_crop(self.images(observations), self.crop_size)
        encoded = self.encode(images, self.vectors(observations, (images.shape[0],)))
        deter, stoch, posterior = self.rssm.step(deter, stoch, prev_action, encoded.embed, episode_start, sample)
        return self.latent(deter, posterior.mean), (deter, stoch)

    def observe_sequence(self, embeds: th.Tensor, actions: th.Tensor, with_prior: bool = True) -> RSSMSequence:
        """Filter ``(T, N, E)`` embeddings with ``(T, N, A)`` actions from the first-step rule (training)."""
        return self.rssm.observe(embeds, actions, with_prior)

    def forward(self, observations: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """SB3's stateless call: the latent of an episode's first step (no previous state)."""
        batch = self.images(observations).shape[0]
        deter, stoch = self.rssm.initial_state(batch, self.images(observations).device)
        state = (deter, stoch, th.zeros(batch, self.rssm.action_dim, device=deter.device))
        # The latent holds the posterior mean, so no sample needs drawing (torch's RNG stays untouched).
        latent, _ = self._filter(observations, state, th.ones(batch, device=deter.device), sample=False)
        return latent


def _split_observation_space(observation_space: gym.Space) -> tuple[str | None, spaces.Box, dict[str, spaces.Box]]:
    """``(image key or None for a plain image Box, the image Box, the vector Boxes by key)``, with clear errors for
    unsupported spaces."""
    if isinstance(observation_space, spaces.Dict):
        images = {
            key: space
            for key, space in observation_space.spaces.items()
            if isinstance(space, spaces.Box) and is_image_space(space, check_channels=False)
        }
        if len(images) != 1:
            raise ValueError(
                f"CoRe's MultiInputPolicy needs exactly one image in the Dict observation space, found {list(images)} "
                f"among {list(observation_space.spaces)}"
            )
        [(image_key, image_space)] = images.items()
        vectors: dict[str, spaces.Box] = {}
        for key, space in observation_space.spaces.items():
            if key == image_key:
                continue
            if not isinstance(space, spaces.Box):
                raise ValueError(f"observation {key!r} must be a Box vector, got {space}")
            vectors[key] = space
        return image_key, image_space, vectors
    if not isinstance(observation_space, spaces.Box) or not is_image_space(observation_space, check_channels=False):
        raise ValueError(
            f"CoRe's CnnPolicy needs uint8 image observations Box(0, 255, (C, H, W)), got {observation_space}; "
            "use MultiInputPolicy for a Dict of an image and vectors"
        )
    return None, observation_space, {}
