"""The SAC half of a CoReSAC update on tiny tensors, against values computed by hand: the TD target (terminated
against truncated, a window's last step), the masked critic loss, the actor loss and the entropy-coefficient loss.

The networks are small deterministic modules with the interface of CoReSAC's (``action_log_prob``, a critic that
returns one Q per head), so each expected number is a line of arithmetic in the test.
"""

from __future__ import annotations

import math

import pytest
import torch as th
from torch import nn

from sb3_core import losses
from sb3_core.buffers import SequenceSamples


class LinearActor(nn.Module):
    """a = 0.5 * latent[..., :1]; log pi = -sum(latent) (any fixed function of the latent will do)."""

    def action_log_prob(self, latent: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return 0.5 * latent[..., :1], -latent.sum(-1)


class TwoHeadCritic(nn.Module):
    """Q1 = sum(latent) + a, Q2 = sum(latent) + 2a, with a learnable offset so the critic has parameters."""

    def __init__(self) -> None:
        super().__init__()
        self.offset = nn.Parameter(th.zeros(()))

    def forward(self, latent: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        base = latent.sum(-1) + self.offset
        return base + actions[..., 0], base + 2.0 * actions[..., 0]


def _batch(rewards: list[list[float]], terminated: list[list[float]], mask: list[list[float]]) -> SequenceSamples:
    """A batch of N sequences of T steps (batch-major), only the fields the SAC half reads."""
    rewards_t = th.tensor(rewards)
    return SequenceSamples(
        observations=th.zeros(0),
        actions=th.zeros(*rewards_t.shape, 1),
        rewards=rewards_t,
        terminated=th.tensor(terminated),
        truncated=th.zeros_like(rewards_t),
        transition_mask=th.tensor(mask),
    )


# One sequence of T = 3 steps, a 2-d latent (time-major (T, N, S)).
LATENT = th.tensor([[[1.0, 0.0]], [[2.0, 1.0]], [[0.5, 0.5]]])
ALPHA, GAMMA = th.tensor(0.1), 0.9


def _soft_value(latent: list[float]) -> float:
    """min(Q1, Q2)(s', a') - alpha * log pi(a'|s') for the stand-in networks, by hand."""
    s, a = sum(latent), 0.5 * latent[0]
    return min(s + a, s + 2 * a) - float(ALPHA) * (-s)


def test_td_target_bootstraps_from_the_next_step_unless_terminated_and_the_last_step_is_its_reward():
    batch = _batch(rewards=[[1.0, 2.0, 3.0]], terminated=[[0.0, 1.0, 0.0]], mask=[[1.0, 1.0, 0.0]])
    target = losses.td_target(LinearActor(), TwoHeadCritic(), LATENT, batch, ALPHA, GAMMA)
    expected = [
        1.0 + GAMMA * _soft_value([2.0, 1.0]),  # step 0: not terminal, bootstraps from step 1's latent
        2.0,  # step 1 terminated: the reward alone, however large the next value
        3.0,  # the window's last step: no next latent inside the window, the reward alone
    ]
    assert target.tolist() == pytest.approx(expected, abs=1e-6)
    # Truncation is not termination: the same step merely truncated bootstraps.
    truncated = _batch(rewards=[[1.0, 2.0, 3.0]], terminated=[[0.0, 0.0, 0.0]], mask=[[1.0, 1.0, 0.0]])
    target = losses.td_target(LinearActor(), TwoHeadCritic(), LATENT, truncated, ALPHA, GAMMA)
    assert float(target[1]) == pytest.approx(2.0 + GAMMA * _soft_value([0.5, 0.5]), abs=1e-6)


def test_critic_loss_is_the_masked_mean_squared_error_summed_over_the_heads():
    critic = TwoHeadCritic()
    actions = th.tensor([[[1.0]], [[-1.0]], [[0.0]]])
    target = th.tensor([0.0, 4.0, 100.0])  # the last target is masked out: it must not count
    mask = th.tensor([1.0, 1.0, 0.0])
    loss = losses.critic_loss(critic, LATENT, actions, target, mask)
    q1 = [1.0 + 1.0, 3.0 - 1.0]
    q2 = [1.0 + 2.0, 3.0 - 2.0]
    expected = sum(sum((q - t) ** 2 for q, t in zip(head, [0.0, 4.0])) / 2 for head in (q1, q2))
    assert float(loss) == pytest.approx(expected, abs=1e-6)
    loss.backward()
    assert critic.offset.grad is not None  # the critic's own parameters learn from it


def test_actor_loss_averages_the_steps_with_a_transition_and_leaves_the_critic_untouched():
    actor, critic = LinearActor(), TwoHeadCritic()
    loss, log_prob = losses.actor_loss(actor, critic, LATENT, ALPHA)
    # Steps 0 and 1 (the last step of a window has no transition): alpha * log pi - min(Q1, Q2).
    per_step = [float(ALPHA) * -sum(s) - min(sum(s) + 0.5 * s[0], sum(s) + s[0]) for s in ([1.0, 0.0], [2.0, 1.0])]
    assert float(loss) == pytest.approx(sum(per_step) / 2, abs=1e-6)
    assert log_prob.tolist() == pytest.approx([-1.0, -3.0])
    assert critic.offset.requires_grad  # switched off for the actor's backward only, then back on


@pytest.mark.parametrize("form", ["authors", "sb3"])
def test_entropy_coefficient_loss_in_both_forms(form):
    log_alpha = th.tensor(math.log(0.2), requires_grad=True)
    log_prob = th.tensor([-1.0, -3.0])
    loss = losses.ent_coef_loss(log_alpha, log_prob, target_entropy=-1.0, form=form)
    if form == "authors":  # -alpha * (H_target + mean log pi)
        expected = -0.2 * (-1.0 + (-2.0))
    else:  # -(log alpha * (log pi + H_target)).mean()
        expected = -math.log(0.2) * ((-1.0 - 1.0) + (-3.0 - 1.0)) / 2
    assert float(loss) == pytest.approx(expected, abs=1e-6)
    loss.backward()
    # Mean log pi (-2) is below the target entropy's negative (1): the policy is too random, so alpha must fall,
    # i.e. the loss grows with log alpha.
    assert float(log_alpha.grad) > 0
