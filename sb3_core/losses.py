"""Every loss of a CoReSAC update, as functions of tensors and networks: the world-model terms (paper section 2.2)
and their weighted sum J_M (:class:`WorldModelObjective`), the TD target, the critic loss, the actor loss and the
entropy coefficient's loss.

Each formula lives here once; :mod:`sb3_core.update` decides what is computed in which order and which optimizer
steps what. Time-major tensors are ``(T, N, ...)``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import torch as th
from torch.nn import functional as F

if TYPE_CHECKING:  # annotations only: the losses need no network class at run time
    from sb3_core.buffers import SequenceSamples
    from sb3_core.policies import CoReActor, CoReCritic, CoReSACPolicy
    from sb3_core.rssm import RSSMSequence


def contrastive_loss(
    features: th.Tensor, predictions: th.Tensor, inverse_temperature: th.Tensor, same_sequence_only: bool = False
) -> th.Tensor:
    """Symmetric InfoNCE of equation 1 between observation encodings ``x`` and their predictions ``y``.

    ``logits[(i,t), (i',t')] = lambda * x_{i,t} . y_{i',t'}``; each encoding must pick its own prediction among
    all candidates and each prediction its own encoding. Equation 1 sums the two cross-entropies over all
    ``(i, t)``; this returns that sum divided by ``2 * N * T`` (the mean of the two mean cross-entropies), so its
    scale does not grow with the batch, as in the authors' code.

    :param features: ``(T, N, D)`` encoder features ``x`` (time-major).
    :param predictions: ``(T, N, D)`` predicted features ``y``.
    :param inverse_temperature: scalar ``lambda > 0``.
    :param same_sequence_only: take the negatives from the other time steps of the same sequence only (the
        paper's "same episode" ablation) instead of from all ``N * T`` pairs.
    """
    if features.shape != predictions.shape:
        raise ValueError(f"features {tuple(features.shape)} and predictions {tuple(predictions.shape)} differ")
    if same_sequence_only:
        x = features.transpose(0, 1)  # (N, T, D): one T x T problem per sequence
        y = predictions.transpose(0, 1)
        logits = inverse_temperature * th.bmm(x, y.transpose(1, 2))  # (N, T, T)
        logits = logits.flatten(0, 1)  # rows (n, t), columns t'
        targets = th.arange(x.shape[1], device=x.device).repeat(x.shape[0])
        by_row = F.cross_entropy(logits, targets)
        by_col = F.cross_entropy((inverse_temperature * th.bmm(y, x.transpose(1, 2))).flatten(0, 1), targets)
        return 0.5 * (by_row + by_col)
    x = features.flatten(0, 1)
    y = predictions.flatten(0, 1)
    logits = inverse_temperature * x @ y.T
    targets = th.arange(x.shape[0], device=x.device)
    return 0.5 * (F.cross_entropy(logits, targets) + F.cross_entropy(logits.T, targets))


def contrastive_chance_level(n_sequences: int, n_steps: int, same_sequence_only: bool = False) -> float:
    """The value of :func:`contrastive_loss` for encodings that carry no information: ``ln(candidates)``.

    Each encoding picks its prediction among ``n_sequences * n_steps`` candidates (or the ``n_steps`` of its own
    sequence with ``same_sequence_only``); a uniform guess costs ``ln`` of that count. A world model whose loss sits
    there has learnt nothing yet.

    :param n_sequences: sequences in the batch.
    :param n_steps: steps per sequence that enter the loss (CoReSAC: ``sequence_length - 1``).
    :param same_sequence_only: negatives from the same sequence only.
    """
    return math.log(n_steps if same_sequence_only else n_sequences * n_steps)


def gaussian_kl(mean_q: th.Tensor, log_std_q: th.Tensor, mean_p: th.Tensor, log_std_p: th.Tensor) -> th.Tensor:
    """Closed-form ``KL(q || p)`` of diagonal Gaussians, summed over the last dimension."""
    var_ratio = th.exp(2.0 * (log_std_q - log_std_p))
    mean_term = (mean_q - mean_p).pow(2) * th.exp(-2.0 * log_std_p)
    return (log_std_p - log_std_q + 0.5 * (var_ratio + mean_term) - 0.5).sum(-1)


def kl_loss(
    posterior: tuple[th.Tensor, th.Tensor],
    prior: tuple[th.Tensor, th.Tensor],
    free_nats: float = 1.0,
    balance: float | None = 0.5,
) -> th.Tensor:
    """``KL(posterior || prior)`` averaged over steps, KL-balanced (the authors') or plain (the paper's equation 2).

    With a ``balance`` the loss is ``(1 - balance) * KL(sg(q) || p) + balance * KL(q || sg(p))`` (the authors'
    ``eta_q``, ``train.py``): its value is the KL, but each side only gets its share of the gradient, so at 0.5 the
    gradient is half the plain KL's. ``balance=None`` is the plain ``KL(q || p)`` with the full gradient on both.
    ``free_nats`` clamps each step's KL from below, per sample and on each side separately, as the authors do
    (``free_kl: 1.0``); 0 disables it.

    :param posterior: ``(mean, log_std)`` of q, each ``(..., Z)``.
    :param prior: ``(mean, log_std)`` of p.
    :param free_nats: lower bound of each per-step KL term.
    :param balance: share of the gradient that moves the posterior, in [0, 1] (``CoReSAC`` checks its ``kl_balance``);
        ``None`` for the plain KL.
    """
    (mean_q, log_std_q), (mean_p, log_std_p) = posterior, prior
    if balance is None:
        return th.clamp(gaussian_kl(mean_q, log_std_q, mean_p, log_std_p), min=free_nats).mean()
    kl_prior_side = gaussian_kl(mean_q.detach(), log_std_q.detach(), mean_p, log_std_p)
    kl_post_side = gaussian_kl(mean_q, log_std_q, mean_p.detach(), log_std_p.detach())
    return (1.0 - balance) * th.clamp(kl_prior_side, min=free_nats).mean() + balance * th.clamp(
        kl_post_side, min=free_nats
    ).mean()


#: Reward losses: the authors' Huber loss (smooth L1, beta = 1; ``train.py``) and the paper's squared error.
REWARD_LOSSES = ("huber", "mse")

#: Inverse-dynamics losses: the authors' ``0.5 * sum (a - a_hat)^2`` and the paper's ``sum (a - a_hat)^2``.
INVERSE_DYNAMICS_LOSSES = ("half_squared", "squared")


def reward_loss(predicted: th.Tensor, rewards: th.Tensor, kind: str = "huber") -> th.Tensor:
    """Reward regression: the authors' Huber loss (``"huber"``, smooth L1 with beta 1) or the paper's squared
    error (``"mse"``), averaged over steps."""
    if kind == "huber":
        return F.smooth_l1_loss(predicted, rewards)
    if kind == "mse":
        return F.mse_loss(predicted, rewards)
    raise ValueError(f"reward loss must be one of {REWARD_LOSSES}, got {kind!r}")


def inverse_dynamics_loss(predicted: th.Tensor, actions: th.Tensor, kind: str = "half_squared") -> th.Tensor:
    """Squared action error summed over action dimensions and averaged over steps: ``0.5 * ||a - a_hat||^2`` as the
    authors compute it (``"half_squared"``), or the paper's ``||a - a_hat||^2`` (``"squared"``)."""
    error = (predicted - actions).pow(2).sum(-1).mean()
    if kind == "half_squared":
        return 0.5 * error
    if kind == "squared":
        return error
    raise ValueError(f"inverse dynamics loss must be one of {INVERSE_DYNAMICS_LOSSES}, got {kind!r}")


@dataclasses.dataclass(frozen=True)
class WorldModelObjective:
    """J_M (paper section 2.2): which terms, in which form, with which weights. The fields are ``CoReSAC``'s options
    of the same names and have no defaults here: ``CoReSAC``'s signature holds them."""

    kl_coef: float
    free_nats: float
    kl_balance: float | None
    representation_loss: str
    contrastive_coef: float
    reconstruction_coef: float
    contrastive_from: str
    contrastive_negatives: str
    reward_coef: float
    reward_loss: str
    inverse_dynamics_coef: float
    inverse_dynamics_loss: str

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
        assert seq.prior is not None, "the world-model losses need the priors: RSSM.observe(..., with_prior=True)"
        terms: dict[str, th.Tensor] = {}
        posterior_state = th.cat([seq.posterior.sample, seq.deter], dim=-1)  # (T, N, S)
        terms["kl_loss"] = kl_loss(
            (seq.posterior.mean[1:], seq.posterior.log_std[1:]),
            (seq.prior.mean[1:], seq.prior.log_std[1:]),
            self.free_nats,
            self.kl_balance,
        )
        if self.representation_loss == "contrastive":
            prior_state = th.cat([seq.prior.sample, seq.deter], dim=-1)
            source = prior_state if self.contrastive_from == "prior" else posterior_state
            terms["contrastive_loss"] = contrastive_loss(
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
            terms["reward_loss"] = reward_loss(predicted, rewards[:-1], self.reward_loss)
        if self.inverse_dynamics_coef > 0:
            predicted = policy.inverse_dynamics_head(th.cat([posterior_state[:-1], posterior_state[1:]], dim=-1))
            terms["inverse_dynamics_loss"] = inverse_dynamics_loss(predicted, actions[:-1], self.inverse_dynamics_loss)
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
        # sum() starts from the int 0, so typeshed says int | Tensor; with at least one tensor term it is a Tensor.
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
    # A Tensor (sum() of tensors from 0; typeshed says int | Tensor). No th.stack: keep the additions' order.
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
