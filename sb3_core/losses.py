"""The CoRe world-model losses (paper section 2.2), as plain functions of tensors.

All functions take time-major or flat tensors and return a scalar; weighting happens in ``CoReSAC.train``.
"""

from __future__ import annotations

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


def gaussian_kl(mean_q: th.Tensor, log_std_q: th.Tensor, mean_p: th.Tensor, log_std_p: th.Tensor) -> th.Tensor:
    """Closed-form ``KL(q || p)`` of diagonal Gaussians, summed over the last dimension."""
    var_ratio = th.exp(2.0 * (log_std_q - log_std_p))
    mean_term = (mean_q - mean_p).pow(2) * th.exp(-2.0 * log_std_p)
    return (log_std_p - log_std_q + 0.5 * (var_ratio + mean_term) - 0.5).sum(-1)


def kl_loss(
    posterior: tuple[th.Tensor, th.Tensor],
    prior: tuple[th.Tensor, th.Tensor],
    free_nats: float = 0.0,
    balance: float = 0.5,
) -> th.Tensor:
    """``KL(posterior || prior)`` averaged over steps, with optional free nats and KL balancing.

    ``balance`` is the share of the gradient that moves the posterior: the loss is
    ``(1 - balance) * KL(sg(q) || p) + balance * KL(q || sg(p))``. Its value is the plain KL for any balance;
    with ``balance=0.5`` the gradient is too (the paper's equation 2), so balancing only matters away from 0.5.
    ``free_nats`` clamps each step's KL from below (per sample, as the authors' code does with 1.0); 0 disables it.

    :param posterior: ``(mean, log_std)`` of q, each ``(..., Z)``.
    :param prior: ``(mean, log_std)`` of p.
    :param free_nats: lower bound of each per-step KL term.
    :param balance: weight of the posterior-side term.
    """
    (mean_q, log_std_q), (mean_p, log_std_p) = posterior, prior
    if balance == 0.5:
        kl = gaussian_kl(mean_q, log_std_q, mean_p, log_std_p)
        return th.clamp(kl, min=free_nats).mean()
    kl_prior_side = gaussian_kl(mean_q.detach(), log_std_q.detach(), mean_p, log_std_p)
    kl_post_side = gaussian_kl(mean_q, log_std_q, mean_p.detach(), log_std_p.detach())
    return (
        (1.0 - balance) * th.clamp(kl_prior_side, min=free_nats).mean()
        + balance * th.clamp(kl_post_side, min=free_nats).mean()
    )


def reward_loss(predicted: th.Tensor, rewards: th.Tensor, kind: str = "mse") -> th.Tensor:
    """Reward regression: the paper's squared error (``"mse"``) or the authors' Huber loss (``"huber"``)."""
    if kind == "mse":
        return F.mse_loss(predicted, rewards)
    if kind == "huber":
        return F.smooth_l1_loss(predicted, rewards)
    raise ValueError(f"reward loss must be 'mse' or 'huber', got {kind!r}")


def inverse_dynamics_loss(predicted: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """``||a_t - a_hat_t||^2`` summed over action dimensions, averaged over steps (paper, section 2.2)."""
    return (predicted - actions).pow(2).sum(-1).mean()
