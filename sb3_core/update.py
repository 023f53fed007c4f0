"""The pieces of one CoReSAC update, each a small function of tensors and networks: encoding a batch of
sequences, the world-model objective J_M, the TD target, the critic loss, the actor loss and the entropy loss.

:class:`sb3_core.CoReSAC` orders them into an update (which optimizer steps when); keeping them here lets each be
read and tested on its own, as SB3 keeps SAC's losses inside ``SAC.train``.
"""

from __future__ import annotations

import contextlib
import dataclasses

import torch as th

from sb3_core import losses
from sb3_core.buffers import SequenceSamples
from sb3_core.extractor import CoReFeaturesExtractor
from sb3_core.policies import CoReActor, CoReCritic, CoReSACPolicy
from sb3_core.rssm import RSSMSequence


def encode_sequences(
    extractor: CoReFeaturesExtractor,
    batch: SequenceSamples,
    pixels: th.Tensor,
    autocast: contextlib.AbstractContextManager,
    with_prior: bool = True,
) -> tuple[th.Tensor, th.Tensor, RSSMSequence]:
    """Encoder and RSSM over a batch of sequences.

    :param extractor: the encoder and RSSM.
    :param batch: the sampled sequences (batch-major).
    :param pixels: ``(N, T, C, S, S)`` crops as floats in [0, 1].
    :param autocast: the context the pixel encoder runs in (bf16 autocast or a null context).
    :param with_prior: compute the RSSM's priors (the critic's second pass does not need them).
    :return: time-major observation features ``x`` (the contrastive target), actions and the RSSM outputs.
    """
    n_seq, n_steps = pixels.shape[:2]
    with autocast:
        image_features = extractor.encoder(pixels.flatten(0, 1))
    image_features = image_features.float().view(n_seq, n_steps, -1).transpose(0, 1)  # (T, N, F)
    vectors = extractor.vectors(batch.observations, (n_seq, n_steps))
    vectors = None if vectors is None else vectors.transpose(0, 1)
    features = extractor.observation_features(image_features, vectors)
    actions = batch.actions.transpose(0, 1)
    return features, actions, extractor.observe_sequence(extractor.embed(features, vectors), actions, with_prior)


@dataclasses.dataclass(frozen=True)
class WorldModelObjective:
    """J_M (paper section 2.2) as the authors compute it by default; the fields are ``CoReSAC``'s options."""

    kl_coef: float = 0.01
    free_nats: float = 1.0
    kl_balance: float | None = 0.5
    representation_loss: str = "contrastive"
    contrastive_coef: float = 1.0
    reconstruction_coef: float = 1.0
    contrastive_from: str = "prior"
    contrastive_negatives: str = "all"
    reward_coef: float = 1.0
    reward_loss: str = "huber"
    inverse_dynamics_coef: float = 1.0
    inverse_dynamics_loss: str = "half_squared"

    def terms(
        self,
        policy: CoReSACPolicy,
        features: th.Tensor,
        actions: th.Tensor,
        rewards: th.Tensor,
        crops: th.Tensor,
        seq: RSSMSequence,
    ) -> dict[str, th.Tensor]:
        """The unweighted terms, each averaged over its steps. Step 0 has no informed prior, so the KL, the
        predicted encoding and the reward start at step 1, as in the authors' code.

        :param features: ``(T, N, F)`` observation features; ``actions``, ``rewards``: time-major, like ``seq``.
        :param crops: ``(N, T, C, S, S)`` uint8 crops (the "Recon" ablation's target).
        """
        terms: dict[str, th.Tensor] = {}
        posterior_state = th.cat([seq.posterior.sample, seq.deter], dim=-1)  # (T, N, S)
        terms["kl_loss"] = losses.kl_loss(
            (seq.posterior.mean[1:], seq.posterior.log_std[1:]),
            (seq.prior.mean[1:], seq.prior.log_std[1:]),
            self.free_nats,
            self.kl_balance,
        )
        if self.representation_loss == "contrastive":
            prior_state = th.cat([seq.prior.sample, seq.deter], dim=-1)
            source = prior_state if self.contrastive_from == "prior" else posterior_state
            terms["contrastive_loss"] = losses.contrastive_loss(
                features[1:],
                policy.observation_decoder(source[1:]),
                policy.inverse_temperature,
                same_sequence_only=self.contrastive_negatives == "same_sequence",
            )
        else:
            assert policy.pixel_decoder is not None
            target = crops.transpose(0, 1).flatten(0, 1).float() / 255.0
            decoded = policy.pixel_decoder(posterior_state.flatten(0, 1))
            terms["reconstruction_loss"] = (decoded - target).pow(2).flatten(1).sum(-1).mean()
        if self.reward_coef > 0:
            # rewards[t] follows action t, so it is predicted from the state after it.
            predicted = policy.reward_head(posterior_state[1:]).squeeze(-1)
            terms["reward_loss"] = losses.reward_loss(predicted, rewards[:-1], self.reward_loss)
        if self.inverse_dynamics_coef > 0:
            predicted = policy.inverse_dynamics_head(th.cat([posterior_state[:-1], posterior_state[1:]], dim=-1))
            terms["inverse_dynamics_loss"] = losses.inverse_dynamics_loss(
                predicted, actions[:-1], self.inverse_dynamics_loss
            )
        return terms

    def total(self, terms: dict[str, th.Tensor]) -> th.Tensor:
        """The weighted sum of ``terms``."""
        weights = {
            "kl_loss": self.kl_coef,
            "contrastive_loss": self.contrastive_coef,
            "reconstruction_loss": self.reconstruction_coef,
            "reward_loss": self.reward_coef,
            "inverse_dynamics_loss": self.inverse_dynamics_coef,
        }
        return sum(weights[name] * value for name, value in terms.items())  # type: ignore[return-value]


def td_target(
    actor: CoReActor,
    critic_target: CoReCritic,
    latent: th.Tensor,
    batch: SequenceSamples,
    ent_coef: th.Tensor,
    gamma: float,
) -> th.Tensor:
    """Soft double-Q targets for every ``(t, n)`` of a window, flat ``(T * N,)``, from the detached online latent.

    The last step of a window has no next latent: its target is the reward alone, which only matters where that
    step is terminal (elsewhere the transition mask drops it).
    """
    n_steps, n_seq = latent.shape[:2]
    rewards = batch.rewards.transpose(0, 1)
    not_terminal = 1.0 - batch.terminated.transpose(0, 1)
    with th.no_grad():
        next_latent = latent[1:].detach().flatten(0, 1)
        next_actions, next_log_prob = actor.action_log_prob(next_latent)
        next_q = th.min(th.stack(critic_target(next_latent, next_actions)), dim=0).values
        next_value = (next_q - ent_coef * next_log_prob).view(n_steps - 1, n_seq)
        next_value = th.cat([next_value, th.zeros_like(next_value[:1])])
        return (rewards + not_terminal * gamma * next_value).reshape(-1)


def critic_loss(
    critic: CoReCritic, latent: th.Tensor, actions: th.Tensor, target: th.Tensor, mask: th.Tensor
) -> th.Tensor:
    """Sum over the Q networks of the masked mean squared Bellman error.

    :param latent: ``(T, N, S)`` latents (attached to Theta when the critic trains it).
    :param actions: ``(T, N, A)`` actions taken.
    :param target: ``(T * N,)`` TD targets.
    :param mask: ``(T * N,)`` 1 for usable transitions.
    """
    q_values = critic(latent.flatten(0, 1), actions.flatten(0, 1))
    count = mask.sum().clamp(min=1.0)
    return sum(((q - target).pow(2) * mask).sum() / count for q in q_values)  # type: ignore[return-value]


def actor_loss(
    actor: CoReActor, critic: CoReCritic, latent: th.Tensor, ent_coef: th.Tensor
) -> tuple[th.Tensor, th.Tensor]:
    """SAC's actor loss ``mean(alpha log pi - min Q)`` over the T - 1 steps of a window that have a transition
    (as the authors average it); the critic's weights get no gradient.

    :param latent: ``(T, N, S)`` latents (detached here).
    :return: the loss and the actions' log-probabilities (for the entropy step).
    """
    detached = latent[:-1].detach().flatten(0, 1)
    critic.requires_grad_(False)  # the actor loss needs dQ/da, not the critic's weight gradients
    try:
        actions, log_prob = actor.action_log_prob(detached)
        q_pi = th.min(th.stack(critic(detached, actions)), dim=0).values
        loss = (ent_coef * log_prob - q_pi).mean()
    finally:
        critic.requires_grad_(True)
    return loss, log_prob


def ent_coef_loss(log_ent_coef: th.Tensor, log_prob: th.Tensor, target_entropy: float, form: str) -> th.Tensor:
    """The entropy coefficient's loss from the actor phase's detached log-probabilities.

    ``"authors"``: ``-alpha (H_target + mean log pi)`` with ``alpha = exp(log alpha)``; ``"sb3"``:
    ``-(log alpha (log pi + H_target)).mean()``.
    """
    if form == "authors":
        return -(th.exp(log_ent_coef) * (target_entropy + log_prob.mean())).sum()
    return -(log_ent_coef * (log_prob + target_entropy)).mean()
