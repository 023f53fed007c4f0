"""The CoRe world-model losses (paper section 2.2), as plain functions of tensors.

All functions take time-major or flat tensors and return a scalar; weighting happens in ``CoReSAC.train``.
"""

from __future__ import annotations

import math

import torch as th
from torch.nn import functional as F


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
        by_col = F.cross_entropy(
            (inverse_temperature * th.bmm(y, x.transpose(1, 2))).flatten(0, 1), targets
        )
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
    :param balance: share of the gradient that moves the posterior, in [0, 1]; ``None`` for the plain KL.
    """
    (mean_q, log_std_q), (mean_p, log_std_p) = posterior, prior
    if balance is None:
        return th.clamp(gaussian_kl(mean_q, log_std_q, mean_p, log_std_p), min=free_nats).mean()
    if not 0.0 <= balance <= 1.0:
        raise ValueError(f"kl_balance must be in [0, 1] or None (plain KL), got {balance}")
    kl_prior_side = gaussian_kl(mean_q.detach(), log_std_q.detach(), mean_p, log_std_p)
    kl_post_side = gaussian_kl(mean_q, log_std_q, mean_p.detach(), log_std_p.detach())
    return (
        (1.0 - balance) * th.clamp(kl_prior_side, min=free_nats).mean()
        + balance * th.clamp(kl_post_side, min=free_nats).mean()
    )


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
