"""CoReSACPolicy: the CoRe features extractor (encoder + RSSM), its auxiliary heads, and SAC's actor and critics.

Everything trainable lives in the policy, so the ``"policy"`` state dict of ``CoReSAC.save`` covers it and
``policy.predict`` works on its own. Parameter sets:

* **model (Theta)**: features extractor, observation-representation decoder, reward head, inverse-dynamics head,
  (optional) pixel decoder and the contrastive inverse temperature; trained by the world-model loss and, by
  default, the critic loss;
* **critic**: the Q heads on ``[latent, action]``; **critic_target**: their Polyak copy (there is no target
  encoder: targets use the online latent, detached, as in the paper and the authors' code);
* **actor**: the tanh-Gaussian head, which only ever sees detached latents.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn
from torch.nn import functional as F

from sb3_core.extractor import CoReFeaturesExtractor
from sb3_core.layers import mlp, orthogonal_init

RolloutState = tuple[th.Tensor, th.Tensor, th.Tensor]
"""Recurrent state while acting: ``(h, s, previous action scaled to [-1, 1])``, each ``(n_envs, ·)``."""


#: Actor distributions: the authors' bounded tanh-Gaussian (``modules.py``, ``TanhGaussianPolicy``) and SB3's.
ACTOR_DISTRIBUTIONS = ("authors", "sb3")


class CoReActor(nn.Module):
    """Tanh-squashed Gaussian policy on the latent: MLP [1024] x 3 -> (mean, log_std), log_std in [-10, 2].

    ``log_std = min + (max - min) * sigmoid(raw)`` (the authors' smooth bound; SB3 clamps instead).

    ``distribution="authors"`` (default) is the authors' ``TanhGaussianPolicy``: the mean is bounded as
    ``5 * tanh(mu / 5)``, the squashed sample is clamped to ``+-(1 - 1e-7)`` and its log-probability uses the exact
    tanh log-determinant ``2 (log 2 - x - softplus(-2x))`` at ``x = atanh(action)``. ``"sb3"`` is SB3's
    ``SquashedDiagGaussianDistribution`` (unbounded mean, ``log(1 - tanh^2 + 1e-6)`` correction).
    """

    #: Bound of the authors' pre-squash mean, and how far the authors keep a squashed sample from +-1.
    MEAN_BOUND = 5.0
    SAMPLE_MARGIN = 1e-7

    def __init__(
        self,
        latent_dim: int,
        action_dim: int,
        net_arch: list[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        log_std_min: float = -10.0,
        log_std_max: float = 2.0,
        distribution: str = "authors",
    ):
        super().__init__()
        if distribution not in ACTOR_DISTRIBUTIONS:
            raise ValueError(f"actor_distribution must be one of {ACTOR_DISTRIBUTIONS}, got {distribution!r}")
        self.net = mlp(latent_dim, net_arch, 2 * action_dim, activation=activation_fn)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max
        self.distribution_kind = distribution
        self.distribution = SquashedDiagGaussianDistribution(action_dim)

    def params(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        mean, raw = self.net(latent).chunk(2, dim=-1)
        if self.distribution_kind == "authors":
            mean = self.MEAN_BOUND * th.tanh(mean / self.MEAN_BOUND)
        return mean, self.log_std_min + (self.log_std_max - self.log_std_min) * th.sigmoid(raw)

    def forward(self, latent: th.Tensor, deterministic: bool = False) -> th.Tensor:
        """Actions in [-1, 1] for flat ``(B, latent_dim)`` latents (``tanh(mean)`` when deterministic)."""
        mean, log_std = self.params(latent)
        if self.distribution_kind == "sb3":
            return self.distribution.actions_from_params(mean, log_std, deterministic=deterministic)
        if deterministic:
            return th.tanh(mean)
        return self._squashed_sample(mean, log_std)[0]

    def action_log_prob(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Reparameterised actions and their log-probabilities (summed over action dimensions), for flat
        ``(B, latent_dim)`` latents; callers flatten ``(T, N, ·)`` first."""
        if latent.dim() != 2:
            raise ValueError(f"action_log_prob expects flat (B, D) latents, got shape {tuple(latent.shape)}")
        mean, log_std = self.params(latent)
        if self.distribution_kind == "sb3":
            return self.distribution.log_prob_from_params(mean, log_std)
        actions, gaussian = self._squashed_sample(mean, log_std)
        pre_squash = 0.5 * (th.log1p(actions) - th.log1p(-actions))  # atanh of the clamped action
        log_det = 2.0 * (math.log(2.0) - pre_squash - F.softplus(-2.0 * pre_squash))
        return actions, (gaussian.log_prob(pre_squash) - log_det).sum(dim=-1)

    def _squashed_sample(self, mean: th.Tensor, log_std: th.Tensor) -> tuple[th.Tensor, th.distributions.Normal]:
        gaussian = th.distributions.Normal(mean, th.exp(log_std))
        limit = 1.0 - self.SAMPLE_MARGIN
        return th.tanh(gaussian.rsample()).clamp(-limit, limit), gaussian


class CoReCritic(nn.Module):
    """``n_critics`` independent Q networks on ``[latent, action]``, MLP [1024] x 3 -> 1 each."""

    def __init__(
        self,
        latent_dim: int,
        action_dim: int,
        net_arch: list[int],
        n_critics: int = 2,
        activation_fn: type[nn.Module] = nn.ReLU,
    ):
        super().__init__()
        self.q_networks = nn.ModuleList(
            [mlp(latent_dim + action_dim, net_arch, 1, activation=activation_fn) for _ in range(n_critics)]
        )

    def forward(self, latent: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        inputs = th.cat([latent, actions], dim=-1)
        return tuple(q(inputs).squeeze(-1) for q in self.q_networks)


class PixelDecoder(nn.Module):
    """Transposed mirror of the pixel encoder, for the "Recon" ablation (reconstruct the crop from the latent)."""

    def __init__(self, latent_dim: int, extractor: CoReFeaturesExtractor, out_channels: int):
        super().__init__()
        convs = [layer for layer in extractor.encoder.convs if isinstance(layer, nn.Conv2d)]
        channels, side, _ = extractor.encoder.conv_output_shape
        self.shape = (channels, side, side)
        self.fc = nn.Linear(latent_dim, channels * side * side)
        # Input sides of the encoder convs, to pick output_padding so the decoder lands exactly on the crop size.
        sides = [extractor.crop_size]
        for conv in convs:
            sides.append((sides[-1] - 3) // conv.stride[0] + 1)
        layers: list[nn.Module] = []
        for index in reversed(range(len(convs))):
            stride = convs[index].stride[0]
            padding = sides[index] - ((sides[index + 1] - 1) * stride + 3)
            last = index == 0
            width = out_channels if last else channels
            layers.append(nn.ConvTranspose2d(channels, width, 3, stride, output_padding=padding))
            if not last:
                layers.append(nn.ReLU())
        self.deconvs = nn.Sequential(*layers)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        return self.deconvs(F.relu(self.fc(latent)).view(-1, *self.shape))


class CoReSACPolicy(BasePolicy):
    """Policy of :class:`sb3_core.CoReSAC`: CoRe world model plus SAC heads (paper appendix A sizes by default).

    :param observation_space: channels-first image ``Box`` or ``Dict`` of one image and vectors.
    :param action_space: ``Box`` action space.
    :param lr_schedule: SB3's learning-rate schedule (optimizers are built by ``CoReSAC``, see ``build_optimizers``).
    :param net_arch: actor and critic widths: a list for both, or ``dict(pi=[...], qf=[...])`` ([1024] x 3).
    :param activation_fn: actor/critic activation (ReLU).
    :param n_critics: number of Q networks (2).
    :param log_std_min: lower bound of the actor's log std (-10).
    :param log_std_max: upper bound of the actor's log std (2).
    :param actor_distribution: ``"authors"`` (bounded mean, clamped sample, exact log-determinant) or ``"sb3"``,
        see :class:`CoReActor`.
    :param decoder_sizes: observation-representation decoder hidden widths ([256, 256], output LayerNorm).
    :param reward_sizes: reward head hidden widths ([128, 128]).
    :param inverse_dynamics_sizes: inverse-dynamics head hidden widths ([128, 128], tanh output).
    :param pixel_decoder: also build a pixel decoder (set by ``CoReSAC`` for ``representation_loss="reconstruction"``).
    :param inverse_temperature_init: raw init ``w`` of the contrastive inverse temperature ``softplus(w)`` (1.0).
    :param features_extractor_class: the encoder + RSSM (:class:`CoReFeaturesExtractor` or a subclass).
    :param features_extractor_kwargs: its keyword arguments (crop size, sizes, gating, ...).
    :param normalize_images: accepted for SB3 compatibility; images are always divided by 255 after cropping.
    :param optimizer_class: optimizer for every part (Adam).
    :param optimizer_kwargs: its keyword arguments, without the learning rate.
    :param share_features_extractor: accepted for SB3 compatibility; must be True (the latent is computed once).
    """

    features_extractor: CoReFeaturesExtractor
    features_extractor_class: type[CoReFeaturesExtractor]
    action_space: spaces.Box  # the constructor refuses other action spaces

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: Sequence[int] | dict[str, list[int]] = (1024, 1024, 1024),
        activation_fn: type[nn.Module] = nn.ReLU,
        n_critics: int = 2,
        log_std_min: float = -10.0,
        log_std_max: float = 2.0,
        actor_distribution: str = "authors",
        decoder_sizes: Sequence[int] = (256, 256),
        reward_sizes: Sequence[int] = (128, 128),
        inverse_dynamics_sizes: Sequence[int] = (128, 128),
        pixel_decoder: bool = False,
        inverse_temperature_init: float = 1.0,
        features_extractor_class: type[CoReFeaturesExtractor] = CoReFeaturesExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = True,
    ):
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"CoReSAC needs a continuous Box action space, got {action_space}")
        if not share_features_extractor:
            raise ValueError("CoReSACPolicy computes one latent for actor and critics: share_features_extractor=True")
        if not issubclass(features_extractor_class, CoReFeaturesExtractor):
            raise TypeError(f"features_extractor_class must subclass CoReFeaturesExtractor: {features_extractor_class}")
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            dict(features_extractor_kwargs or {}),
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
        )
        if isinstance(net_arch, dict):
            actor_arch, critic_arch = net_arch["pi"], net_arch["qf"]
        else:
            net_arch = actor_arch = critic_arch = list(net_arch)
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.n_critics = n_critics
        self.log_std_min, self.log_std_max = log_std_min, log_std_max
        self.actor_distribution = actor_distribution
        self.decoder_sizes = list(decoder_sizes)
        self.reward_sizes = list(reward_sizes)
        self.inverse_dynamics_sizes = list(inverse_dynamics_sizes)
        self.pixel_decoder_enabled = pixel_decoder
        self.inverse_temperature_init = inverse_temperature_init
        action_dim = int(np.prod(action_space.shape))
        self.action_dim = action_dim

        # --- world model (Theta)
        self.features_extractor = self.features_extractor_class(
            observation_space, action_dim=action_dim, **self.features_extractor_kwargs
        )
        extractor = self.features_extractor
        state_dim = extractor.features_dim
        self.observation_decoder = mlp(state_dim, self.decoder_sizes, extractor.feature_dim, output_layer_norm=True)
        self.reward_head = mlp(state_dim, self.reward_sizes, 1)
        self.inverse_dynamics_head = mlp(
            2 * state_dim, self.inverse_dynamics_sizes, action_dim, output_activation=nn.Tanh
        )
        image_channels = extractor.encoder.in_channels
        self.pixel_decoder = PixelDecoder(state_dim, extractor, image_channels) if pixel_decoder else None
        self.raw_inverse_temperature = nn.Parameter(th.tensor(float(inverse_temperature_init)))
        for head in (self.observation_decoder, self.reward_head, self.inverse_dynamics_head, self.pixel_decoder):
            if head is not None:
                head.apply(orthogonal_init)

        # --- SAC heads
        self.actor = CoReActor(
            state_dim, action_dim, list(actor_arch), activation_fn, log_std_min, log_std_max, actor_distribution
        )
        self.critic = CoReCritic(state_dim, action_dim, list(critic_arch), n_critics, activation_fn)
        for sac_head in (self.actor, self.critic):
            sac_head.apply(orthogonal_init)
        self.critic_target = copy.deepcopy(self.critic)
        self.critic_target.requires_grad_(False)

        self.model_optimizer: th.optim.Optimizer | None = None
        self.critic_optimizer: th.optim.Optimizer | None = None
        self.actor_optimizer: th.optim.Optimizer | None = None

    # ------------------------------------------------------------------------------------------ parameters
    @property
    def inverse_temperature(self) -> th.Tensor:
        """The contrastive inverse temperature ``lambda = softplus(w)`` (1.313 at init)."""
        return F.softplus(self.raw_inverse_temperature)

    def model_modules(self) -> list[nn.Module]:
        """The networks of Theta (without the inverse temperature)."""
        modules: list[nn.Module] = [self.features_extractor, self.observation_decoder, self.reward_head]
        modules.append(self.inverse_dynamics_head)
        return modules + ([self.pixel_decoder] if self.pixel_decoder is not None else [])

    def model_parameters(self) -> list[nn.Parameter]:
        """All parameters of Theta, inverse temperature included (what the world-model gradient clip covers)."""
        return [p for module in self.model_modules() for p in module.parameters()] + [self.raw_inverse_temperature]

    def build_optimizers(
        self,
        model_lr: float,
        critic_lr: float,
        actor_lr: float,
        inverse_temperature_lr: float,
        critic_model_lr: float | None = None,
    ) -> None:
        """Create the three optimizers. Each param group keeps its initial lr as ``"base_lr"`` for schedules.

        :param model_lr: lr of Theta's networks.
        :param critic_lr: lr of the Q heads.
        :param actor_lr: lr of the actor.
        :param inverse_temperature_lr: lr of the contrastive inverse temperature (in the model optimizer).
        :param critic_model_lr: if given, the critic optimizer also holds the encoder and RSSM at this lr, with its
            own Adam moments (the authors' sequential update, where the critic loss steps Theta separately; their
            critic Adam steps Theta at the model's lr, see ``CoReSAC._critic_model_lr``).
        """
        kwargs = _fast_adam(self.optimizer_class, self.optimizer_kwargs, self.device)

        def groups(*pairs: tuple[list[nn.Parameter], float]) -> list[dict[str, Any]]:
            return [{"params": params, "lr": lr, "base_lr": lr} for params, lr in pairs]

        model_params = [p for module in self.model_modules() for p in module.parameters()]
        self.model_optimizer = self.optimizer_class(
            groups((model_params, model_lr), ([self.raw_inverse_temperature], inverse_temperature_lr)), **kwargs
        )
        critic_groups = [(list(self.critic.parameters()), critic_lr)]
        if critic_model_lr is not None:
            critic_groups.append(([p for p in self.features_extractor.parameters()], critic_model_lr))
        self.critic_optimizer = self.optimizer_class(groups(*critic_groups), **kwargs)
        self.actor_optimizer = self.optimizer_class(groups((list(self.actor.parameters()), actor_lr)), **kwargs)

    def optimizers(self) -> list[th.optim.Optimizer]:
        if self.model_optimizer is None or self.critic_optimizer is None or self.actor_optimizer is None:
            raise RuntimeError("optimizers are not built yet (CoReSAC._setup_model calls build_optimizers)")
        return [self.model_optimizer, self.critic_optimizer, self.actor_optimizer]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                n_critics=self.n_critics,
                log_std_min=self.log_std_min,
                log_std_max=self.log_std_max,
                actor_distribution=self.actor_distribution,
                decoder_sizes=self.decoder_sizes,
                reward_sizes=self.reward_sizes,
                inverse_dynamics_sizes=self.inverse_dynamics_sizes,
                pixel_decoder=self.pixel_decoder_enabled,
                inverse_temperature_init=self.inverse_temperature_init,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                lr_schedule=self._dummy_schedule,
            )
        )
        return data

    # ------------------------------------------------------------------------------------------ acting
    def initial_state(self, n_envs: int) -> RolloutState:
        """Zero rollout state for ``n_envs`` environments."""
        deter, stoch = self.features_extractor.rssm.initial_state(n_envs, self.device)
        return deter, stoch, th.zeros(n_envs, self.action_dim, device=self.device)

    def step(
        self,
        observations: PyTorchObs,
        state: RolloutState,
        episode_start: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, RolloutState]:
        """Filter one step and act: returns scaled actions in [-1, 1] and the new state (holding those actions)."""
        latent, (deter, stoch) = self.features_extractor.filter_step(observations, state, episode_start, deterministic)
        actions = self.actor(latent, deterministic=deterministic)
        return actions, (deter, stoch, actions)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Stateless action (an episode's first step); use :meth:`predict` with ``state`` for recurrence."""
        return self.actor(self.features_extractor(observation), deterministic=deterministic)

    def forward(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(observation, deterministic=deterministic)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Action and next recurrent state; pure (the training rollout latent is untouched).

        :param observation: one observation or a batch (HWC or CHW images).
        :param state: ``(h, s, previous scaled action)`` as returned by the last call; ``None`` starts an episode
            in every env.
        :param episode_start: per-env flags; where true the observation is an episode's first and the state is
            not used (``h = 0``, no GRU step).
        :param deterministic: deterministic actions (``tanh`` of the mean). The filter still propagates posterior
            samples, as in the authors' evaluation, unless the extractor has
            ``propagate_mean_when_deterministic=True``.
        :return: actions in the env's bounds and the new state (numpy arrays, with a batch dimension).
        """
        self.set_training_mode(False)
        obs_tensor, vectorized = self.obs_to_tensor(observation)
        n_envs = self.features_extractor.images(obs_tensor).shape[0]
        if state is None:
            torch_state = self.initial_state(n_envs)
        else:
            if len(state) != 3:
                raise ValueError("state must be the (h, s, previous action) tuple returned by predict, or None")
            deter, stoch, action = (
                th.as_tensor(np.asarray(part), dtype=th.float32, device=self.device).reshape(n_envs, -1)
                for part in state
            )
            torch_state = (deter, stoch, action)
        starts = np.full(n_envs, 1.0 if state is None else 0.0, dtype=np.float32)
        if episode_start is not None and state is not None:
            starts = np.asarray(episode_start, dtype=np.float32).reshape(n_envs)
        with th.no_grad():
            starts_tensor = th.as_tensor(starts, device=self.device)
            actions, new_state = self.step(obs_tensor, torch_state, starts_tensor, deterministic)
        actions_np = self.unscale_action(actions.cpu().numpy().reshape((-1, *self.action_space.shape)))
        if not vectorized:
            actions_np = actions_np.squeeze(axis=0)
        return actions_np, tuple(part.cpu().numpy() for part in new_state)

    def gating_masks(self, observation: np.ndarray | dict[str, np.ndarray]) -> np.ndarray:
        """Gating-network masks ``(B, S, S)`` for the centre crops of a batch of observations (for pictures)."""
        self.set_training_mode(False)
        obs_tensor, _ = self.obs_to_tensor(observation)
        with th.no_grad():
            return self.features_extractor.gating_masks(obs_tensor).cpu().numpy()


def _fast_adam(optimizer_class: type[th.optim.Optimizer], kwargs: dict[str, Any], device: th.device) -> dict[str, Any]:
    """Adam's keyword arguments with ``fused=True`` where torch supports it on ``device`` and the caller chose no
    implementation: the same update in one kernel per step instead of several per tensor (3x less optimizer time
    on the CPU for CoRe's 10M parameters)."""
    if optimizer_class is not th.optim.Adam or {"fused", "foreach"} & kwargs.keys():
        return kwargs
    try:
        probe = th.zeros(1, device=device, requires_grad=True)
        th.optim.Adam([probe], fused=True)
    except (RuntimeError, ValueError, TypeError):  # older torch: no fused Adam on this device
        return kwargs
    return {**kwargs, "fused": True}


CnnPolicy = CoReSACPolicy
MultiInputPolicy = CoReSACPolicy
