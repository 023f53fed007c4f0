"""CoRe losses and crops against direct computations."""

from __future__ import annotations

import math

import pytest
import torch as th
from torch.distributions import Normal, kl_divergence

from sb3_core import losses
from sb3_core.augmentation import center_crop, crop_at, random_sequence_crop


def direct_equation_1(x: th.Tensor, y: th.Tensor, lam: float, same_sequence: bool = False) -> float:
    """Equation 1 of the paper written as its two sums, with explicit loops over (i, t) and (i', t')."""
    n_steps, n_seq = x.shape[:2]
    pairs = [(i, t) for i in range(n_seq) for t in range(n_steps)]
    total = 0.0
    for i, t in pairs:
        candidates = [(j, s) for j, s in pairs if not same_sequence or j == i]
        positive = lam * float(x[t, i] @ y[t, i])
        by_x = [lam * float(x[t, i] @ y[s, j]) for j, s in candidates]
        by_y = [lam * float(x[s, j] @ y[t, i]) for j, s in candidates]
        total -= positive - math.log(sum(math.exp(v) for v in by_x))
        total -= positive - math.log(sum(math.exp(v) for v in by_y))
    return total


@pytest.mark.parametrize("same_sequence", [False, True])
def test_contrastive_loss_is_equation_1(same_sequence: bool) -> None:
    gen = th.Generator().manual_seed(0)
    x = th.randn(5, 3, 4, generator=gen, dtype=th.float64)  # (T, N, D)
    y = th.randn(5, 3, 4, generator=gen, dtype=th.float64)
    lam = 0.7
    loss = losses.contrastive_loss(x, y, th.tensor(lam, dtype=th.float64), same_sequence_only=same_sequence)
    # Equation 1 sums 2 * N * T cross-entropies; the implementation averages them.
    assert loss.item() == pytest.approx(direct_equation_1(x, y, lam, same_sequence) / (2 * 5 * 3), rel=1e-10)


def test_same_sequence_negatives_ignore_other_sequences() -> None:
    gen = th.Generator().manual_seed(1)
    x, y = th.randn(4, 2, 3, generator=gen), th.randn(4, 2, 3, generator=gen)
    lam = th.tensor(1.0)
    y_changed = y.clone()
    y_changed[:, 1] += 5.0  # only sequence 1 changes
    # With same-sequence negatives, sequence 0's terms do not see sequence 1 at all ...
    sequence_0 = losses.contrastive_loss(x[:, :1], y[:, :1], lam, same_sequence_only=True)
    full = losses.contrastive_loss(x, y, lam, same_sequence_only=True)
    full_changed = losses.contrastive_loss(x, y_changed, lam, same_sequence_only=True)
    sequence_1_changed = losses.contrastive_loss(x[:, 1:], y_changed[:, 1:], lam, same_sequence_only=True)
    assert full_changed.item() == pytest.approx(0.5 * (sequence_0.item() + sequence_1_changed.item()), rel=1e-5)
    # ... while with all negatives they do.
    assert losses.contrastive_loss(x, y, lam).item() != pytest.approx(full.item())


def test_contrastive_gradient_reaches_temperature_and_both_sides() -> None:
    x = th.randn(3, 2, 4, requires_grad=True)
    y = th.randn(3, 2, 4, requires_grad=True)
    raw = th.tensor(1.0, requires_grad=True)
    losses.contrastive_loss(x, y, th.nn.functional.softplus(raw)).backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert y.grad is not None and y.grad.abs().sum() > 0
    assert raw.grad is not None and raw.grad != 0


def test_gaussian_kl_matches_torch_distributions() -> None:
    gen = th.Generator().manual_seed(2)
    mq, mp = th.randn(6, 5, generator=gen), th.randn(6, 5, generator=gen)
    sq, sp = 0.5 * th.randn(6, 5, generator=gen), 0.5 * th.randn(6, 5, generator=gen)
    expected = kl_divergence(Normal(mq, sq.exp()), Normal(mp, sp.exp())).sum(-1)
    assert th.allclose(losses.gaussian_kl(mq, sq, mp, sp), expected, atol=1e-5)


def _gaussians(seed: int) -> tuple[tuple[th.Tensor, th.Tensor], tuple[th.Tensor, th.Tensor]]:
    gen = th.Generator().manual_seed(seed)
    q = (th.randn(8, 4, generator=gen, dtype=th.float64), 0.1 * th.randn(8, 4, generator=gen, dtype=th.float64))
    p = (th.randn(8, 4, generator=gen, dtype=th.float64), 0.1 * th.randn(8, 4, generator=gen, dtype=th.float64))
    return q, p


def test_kl_loss_free_nats_and_balance() -> None:
    q, p = _gaussians(3)
    per_step = losses.gaussian_kl(*q, *p)
    assert losses.kl_loss(q, p, free_nats=0.0).item() == pytest.approx(per_step.mean().item(), rel=1e-9)
    big = float(per_step.max()) + 1.0
    assert losses.kl_loss(q, p, free_nats=big).item() == pytest.approx(big)
    # Balancing changes gradients, not the value.
    assert losses.kl_loss(q, p, 0.0, balance=0.8).item() == pytest.approx(per_step.mean().item(), rel=1e-9)
    mq = q[0].clone().requires_grad_(True)
    losses.kl_loss((mq, q[1]), p, balance=0.0).backward()  # posterior gets no gradient at balance 0
    assert mq.grad is not None and mq.grad.abs().sum() == 0


@pytest.mark.parametrize("balance", [0.0, 0.3, 0.5, 0.8, 1.0])
def test_balanced_kl_gradient_is_each_sides_share_of_the_plain_one(balance: float) -> None:
    """At every balance, d/d(prior) is (1 - balance) and d/d(posterior) is balance times the plain KL's gradient
    (so half of it at 0.5, as in the authors' eta_q form); no special case at 0.5."""
    q, p = _gaussians(4)

    def grads(kl_balance: float | None) -> tuple[th.Tensor, th.Tensor]:
        mean_q, mean_p = q[0].clone().requires_grad_(True), p[0].clone().requires_grad_(True)
        losses.kl_loss((mean_q, q[1]), (mean_p, p[1]), free_nats=0.0, balance=kl_balance).backward()
        assert mean_q.grad is not None and mean_p.grad is not None
        return mean_q.grad, mean_p.grad

    plain_q, plain_p = grads(None)
    balanced_q, balanced_p = grads(balance)
    assert th.allclose(balanced_p, (1.0 - balance) * plain_p, rtol=1e-12, atol=1e-15)
    assert th.allclose(balanced_q, balance * plain_q, rtol=1e-12, atol=1e-15)


def test_free_nats_default_to_one_nat_per_sample_on_each_side() -> None:
    q, p = _gaussians(5)
    per_step = losses.gaussian_kl(*q, *p)
    assert (per_step < 1.0).any() and (per_step > 1.0).any()  # the clamp matters for some samples only
    assert losses.kl_loss(q, p).item() == pytest.approx(per_step.clamp(min=1.0).mean().item(), rel=1e-12)
    # A sample under the clamp sends no gradient.
    mean_q = q[0].clone().requires_grad_(True)
    losses.kl_loss((mean_q, q[1]), p).backward()
    assert mean_q.grad is not None
    assert (mean_q.grad[per_step < 1.0] == 0).all() and (mean_q.grad[per_step > 1.0] != 0).any()


def test_reward_and_inverse_dynamics_losses() -> None:
    predicted, target = th.tensor([0.0, 2.0]), th.tensor([1.0, 0.0])
    # The authors' Huber loss is the default; the paper's squared error stays reachable.
    assert losses.reward_loss(predicted, target).item() == pytest.approx((0.5 + 1.5) / 2)
    assert losses.reward_loss(predicted, target, "mse").item() == pytest.approx((1 + 4) / 2)
    with pytest.raises(ValueError, match="huber"):
        losses.reward_loss(predicted, target, "l1")
    a_hat, a = th.tensor([[0.0, 1.0], [1.0, 1.0]]), th.tensor([[1.0, 1.0], [0.0, -1.0]])
    # The authors' 0.5 * sum of squares by default, the paper's sum of squares as an option.
    assert losses.inverse_dynamics_loss(a_hat, a).item() == pytest.approx(0.5 * (1 + 5) / 2)
    assert losses.inverse_dynamics_loss(a_hat, a, "squared").item() == pytest.approx((1 + 5) / 2)
    with pytest.raises(ValueError, match="half_squared"):
        losses.inverse_dynamics_loss(a_hat, a, "l1")


def coordinate_frames(n_seq: int, n_steps: int, size: int) -> th.Tensor:
    """Frames whose channel 0 holds the row, channel 1 the column and channel 2 the time step."""
    rows = th.arange(size).view(size, 1).expand(size, size)
    cols = th.arange(size).view(1, size).expand(size, size)
    frames = th.zeros(n_seq, n_steps, 3, size, size, dtype=th.uint8)
    frames[:, :, 0], frames[:, :, 1] = rows, cols
    frames[:, :, 2] = th.arange(n_steps).view(1, n_steps, 1, 1)
    return frames


def test_random_crop_is_shared_across_a_sequence() -> None:
    frames = coordinate_frames(n_seq=16, n_steps=5, size=30)
    th.manual_seed(0)
    crops = random_sequence_crop(frames, 12)
    assert crops.shape == (16, 5, 3, 12, 12)
    tops, lefts = crops[:, :, 0, 0, 0], crops[:, :, 1, 0, 0]
    assert (tops == tops[:, :1]).all() and (lefts == lefts[:, :1]).all()  # one offset per sequence
    assert len(set(zip(tops[:, 0].tolist(), lefts[:, 0].tolist()))) > 1  # offsets differ between sequences
    assert (crops[:, :, 2] == th.arange(5).view(1, 5, 1, 1)).all()  # time order kept
    # Each crop is a contiguous window.
    assert (crops[:, :, 0] == tops[:, :, None, None] + th.arange(12).view(1, 1, 12, 1)).all()
    assert (crops[:, :, 1] == lefts[:, :, None, None] + th.arange(12).view(1, 1, 1, 12)).all()


def test_crop_at_and_center_crop() -> None:
    frames = coordinate_frames(n_seq=2, n_steps=1, size=10)
    crops = crop_at(frames, th.tensor([0, 6]), th.tensor([3, 1]), 4)
    assert crops[0, 0, 0, 0, 0] == 0 and crops[0, 0, 1, 0, 0] == 3
    assert crops[1, 0, 0, -1, -1] == 9 and crops[1, 0, 1, -1, -1] == 4
    centre = center_crop(frames[:, 0], 4)
    assert centre[0, 0, 0, 0] == 3 and centre[0, 1, 0, 0] == 3
    with pytest.raises(ValueError, match="crop_size=12"):
        center_crop(frames[:, 0], 12)
