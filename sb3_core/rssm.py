"""The recurrent state-space model of CoRe (paper appendix A.1).

    h_t          = GRUCell(h_{t-1}, GRU_MLP(s_{t-1}, a_{t-1}))
    prior        = PriorMLP(h_t)                      -> mean, std of s_hat_t
    posterior    = PosteriorMLP(h_t, ObsMLP(x_t))     -> mean, std of s_t
    s_t          = mean + std * eps                   (reparameterised sample, fed to the next step)

The latent state is ``[s, h]`` (stochastic first, as in the authors' code). The first step of a sequence (or of an
episode) takes **no** GRU step, as in the authors' code (``world_model.py``, ``Dynamics.imagine_step`` with no
previous action): ``h_0 = 0`` and the prior is the initial ``N(0, I)``; only the posterior reads the observation.
Training windows, rollouts and ``predict(state=None)`` all use this one rule. (A GRU step from the zero state would
put a LayerNorm on an all-zero input, whose Jacobian ``gamma / sqrt(eps)`` of about 316 inflates the gradients.)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_core.layers import mlp


class Gaussian(NamedTuple):
    """A diagonal Gaussian with its reparameterised sample."""

    mean: th.Tensor
    log_std: th.Tensor
    sample: th.Tensor


class RSSMSequence(NamedTuple):
    """Time-major ``(T, N, ...)`` outputs of :meth:`RSSM.observe` (``prior`` is ``None`` when not computed)."""

    deter: th.Tensor
    prior: Gaussian | None
    posterior: Gaussian


class LayerNormGRUCell(nn.Module):
    """GRU cell with one fused input/hidden projection and a LayerNorm on it (the Dreamer-style cell the authors use).

    The update gate has a -1 bias so the cell starts by mostly keeping its state.
    """

    def __init__(self, input_size: int, hidden_size: int):
        super().__init__()
        self.hidden_size = hidden_size
        self.linear = nn.Linear(input_size + hidden_size, 3 * hidden_size, bias=False)
        self.norm = nn.LayerNorm(3 * hidden_size)

    def forward(self, inputs: th.Tensor, hidden: th.Tensor) -> th.Tensor:
        parts = self.norm(self.linear(th.cat([inputs, hidden], dim=-1)))
        reset, candidate, update = parts.split(self.hidden_size, dim=-1)
        reset = th.sigmoid(reset)
        candidate = th.tanh(reset * candidate)
        update = th.sigmoid(update - 1.0)
        return update * candidate + (1.0 - update) * hidden


class GaussianHead(nn.Module):
    """Maps features to ``(mean, log_std)``.

    ``"layernorm"`` (the authors' code): a LayerNorm with affine over the concatenated ``[mean, log_std]``, then
    ``log_std`` clamped to [-10, 10]; no minimum std. ``"softplus"`` (Dreamer): ``std = softplus(raw) + min_std``.
    The paper does not specify the parameterisation.
    """

    def __init__(self, input_dim: int, hidden_sizes: list[int], latent_dim: int, kind: str, min_std: float):
        super().__init__()
        if kind not in ("layernorm", "softplus"):
            raise ValueError(f"gaussian_head must be 'layernorm' or 'softplus', got {kind!r}")
        self.kind, self.min_std = kind, min_std
        self.net = mlp(input_dim, hidden_sizes, 2 * latent_dim)
        self.norm = nn.LayerNorm(2 * latent_dim) if kind == "layernorm" else nn.Identity()

    def forward(self, inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        mean, raw = self.norm(self.net(inputs)).chunk(2, dim=-1)
        if self.kind == "layernorm":
            return mean, raw.clamp(-10.0, 10.0)
        return mean, th.log(F.softplus(raw) + self.min_std)


class RSSM(nn.Module):
    """CoRe's RSSM: ObsMLP, GRU_MLP, GRUCell, PriorMLP and PosteriorMLP with the paper's default sizes.

    :param obs_feature_dim: width of the observation features fed to ObsMLP (encoder output plus any vector).
    :param action_dim: action dimension.
    :param deterministic_dim: GRU state size (200).
    :param stochastic_dim: Gaussian state size (64, from the authors' code; the paper does not give it).
    :param obs_mlp_sizes: ObsMLP widths ([256, 256], LayerNorm on the output).
    :param gru_mlp_sizes: GRU_MLP widths ([400, 400]).
    :param prior_sizes: PriorMLP hidden widths ([400, 400, 400]).
    :param posterior_sizes: PosteriorMLP hidden widths ([400, 400]).
    :param gaussian_head: ``"layernorm"`` or ``"softplus"``, see :class:`GaussianHead`.
    :param min_std: minimum std of the ``"softplus"`` head.
    :param layer_norm_gru: use :class:`LayerNormGRUCell` (authors) instead of ``torch.nn.GRUCell``.
    """

    def __init__(
        self,
        obs_feature_dim: int,
        action_dim: int,
        deterministic_dim: int = 200,
        stochastic_dim: int = 64,
        obs_mlp_sizes: Sequence[int] = (256, 256),
        gru_mlp_sizes: Sequence[int] = (400, 400),
        prior_sizes: Sequence[int] = (400, 400, 400),
        posterior_sizes: Sequence[int] = (400, 400),
        gaussian_head: str = "layernorm",
        min_std: float = 0.1,
        layer_norm_gru: bool = True,
    ):
        super().__init__()
        obs_mlp_sizes, gru_mlp_sizes = list(obs_mlp_sizes), list(gru_mlp_sizes)
        prior_sizes, posterior_sizes = list(prior_sizes), list(posterior_sizes)
        self.deterministic_dim, self.stochastic_dim, self.action_dim = deterministic_dim, stochastic_dim, action_dim
        self.embed_dim = obs_mlp_sizes[-1]
        self.obs_mlp = mlp(obs_feature_dim, obs_mlp_sizes[:-1], obs_mlp_sizes[-1], output_layer_norm=True)
        self.gru_mlp = mlp(stochastic_dim + action_dim, gru_mlp_sizes[:-1], gru_mlp_sizes[-1], output_activation=nn.ELU)
        gru_input = gru_mlp_sizes[-1]
        gru_class = LayerNormGRUCell if layer_norm_gru else nn.GRUCell
        self.gru = gru_class(gru_input, deterministic_dim)
        self.prior = GaussianHead(deterministic_dim, prior_sizes, stochastic_dim, gaussian_head, min_std)
        self.posterior = GaussianHead(
            deterministic_dim + self.embed_dim, posterior_sizes, stochastic_dim, gaussian_head, min_std
        )

    @property
    def state_dim(self) -> int:
        """Width of the latent state ``[s, h]``."""
        return self.stochastic_dim + self.deterministic_dim

    def initial_state(self, batch_size: int, device: th.device) -> tuple[th.Tensor, th.Tensor]:
        """Zero ``(h, s)`` for ``batch_size`` sequences."""
        return (
            th.zeros(batch_size, self.deterministic_dim, device=device),
            th.zeros(batch_size, self.stochastic_dim, device=device),
        )

    def initial_prior(self, batch_size: int, device: th.device, dtype: th.dtype, sample: bool = True) -> Gaussian:
        """The prior of a first step: ``N(0, I)`` over ``s_0`` (mean 0, log std 0)."""
        zeros = th.zeros(batch_size, self.stochastic_dim, device=device, dtype=dtype)
        return self._gaussian(zeros, zeros, sample)

    @staticmethod
    def _gaussian(mean: th.Tensor, log_std: th.Tensor, sample: bool) -> Gaussian:
        # Without sampling the "sample" is the mean, and torch's RNG is left untouched (pure deterministic acting).
        return Gaussian(mean, log_std, mean + th.exp(log_std) * th.randn_like(mean) if sample else mean)

    def transition(
        self, deter: th.Tensor, stoch: th.Tensor, prev_action: th.Tensor, sample: bool = True
    ) -> tuple[th.Tensor, Gaussian]:
        """Advance the GRU with ``(s_{t-1}, a_{t-1})`` and return ``h_t`` and the prior over ``s_t``."""
        deter = self.gru(self.gru_mlp(th.cat([stoch, prev_action], dim=-1)), deter)
        mean, log_std = self.prior(deter)
        return deter, self._gaussian(mean, log_std, sample)

    def correct(self, deter: th.Tensor, embed: th.Tensor, sample: bool = True) -> Gaussian:
        """The posterior over ``s_t`` given ``h_t`` and the embedded observation."""
        mean, log_std = self.posterior(th.cat([deter, embed], dim=-1))
        return self._gaussian(mean, log_std, sample)

    def step(
        self,
        deter: th.Tensor,
        stoch: th.Tensor,
        prev_action: th.Tensor,
        embed: th.Tensor,
        first: th.Tensor,
        sample: bool = True,
    ) -> tuple[th.Tensor, th.Tensor, Gaussian]:
        """One filtering step. Returns ``(h_t, s_t, posterior)``; ``s_t`` is the posterior mean unless ``sample``.

        :param first: ``(B,)`` 1 where ``embed`` is the first observation of an episode: there ``h_t = 0`` with no
            GRU step, whatever the state passed in.
        """
        advanced, _ = self.transition(deter, stoch, prev_action, sample=False)  # acting needs no prior sample
        deter = th.where(first.bool().unsqueeze(-1), th.zeros_like(advanced), advanced)
        posterior = self.correct(deter, embed, sample=sample)
        return deter, posterior.sample, posterior

    def observe(self, embeds: th.Tensor, actions: th.Tensor, with_prior: bool = True) -> RSSMSequence:
        """Filter a batch of sequences, each starting an episode-like filter at ``t = 0``, propagating posterior
        samples. Step 0 takes no GRU step (``h_0 = 0``, prior ``N(0, I)``); step ``t > 0`` advances the GRU with
        ``(s_{t-1}, actions[t-1])``.

        Only the GRU and the posterior feed back, so they run step by step; the prior heads of all steps run as one
        batch after the loop. The noise is drawn first, one call per sample in the order a step-by-step filter
        draws it (initial prior, then posterior 0, prior 1, posterior 1, ...: the authors' order), so the batching
        changes no random number.

        :param embeds: ``(T, N, E)`` ObsMLP outputs.
        :param actions: ``(T, N, A)``; ``actions[t]`` is taken after observation ``t``.
        :param with_prior: compute the priors (the world-model losses need them; the critic's second pass does
            not, and then ``prior`` is ``None``; their noise is drawn all the same).
        """
        n_steps, batch = embeds.shape[:2]
        like = embeds.new_empty(batch, self.stochastic_dim)
        initial_noise = th.randn_like(like)
        posterior_noise, prior_noise = [], []
        for t in range(n_steps):
            if t > 0:
                prior_noise.append(th.randn_like(like))
            posterior_noise.append(th.randn_like(like))
        deter = th.zeros(batch, self.deterministic_dim, device=embeds.device, dtype=embeds.dtype)
        deters, means, log_stds = [], [], []
        samples: list[th.Tensor] = []  # read (samples[-1]) before its first append
        for t in range(n_steps):
            if t > 0:
                deter = self.gru(self.gru_mlp(th.cat([samples[-1], actions[t - 1]], dim=-1)), deter)
            mean, log_std = self.posterior(th.cat([deter, embeds[t]], dim=-1))
            deters.append(deter)
            means.append(mean)
            log_stds.append(log_std)
            samples.append(mean + th.exp(log_std) * posterior_noise[t])
        deter_seq = th.stack(deters)
        posterior = Gaussian(th.stack(means), th.stack(log_stds), th.stack(samples))
        prior = None
        if with_prior:
            zeros = th.zeros_like(initial_noise)
            if n_steps > 1:
                prior_mean, prior_log_std = self.prior(deter_seq[1:])
                prior_sample = prior_mean + th.exp(prior_log_std) * th.stack(prior_noise)
                prior = Gaussian(
                    th.cat([zeros[None], prior_mean]),
                    th.cat([zeros[None], prior_log_std]),
                    th.cat([initial_noise[None], prior_sample]),
                )
            else:
                prior = Gaussian(zeros[None], zeros[None], initial_noise[None])
        return RSSMSequence(deter=deter_seq, prior=prior, posterior=posterior)
