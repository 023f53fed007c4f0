"""One CoReSAC gradient update, in the authors' order: world model (with the critic's step on it), critic, actor,
entropy coefficient and target critics.

:meth:`sb3_core.CoReSAC.train` calls :func:`gradient_update` once per gradient step. This module decides what is
computed, in which order, and which optimizer steps what; the formulas are in :mod:`sb3_core.losses`. The path of
the batch: ``CoReSAC(batch_size=...)`` -> ``SAC.batch_size`` -> ``train(gradient_steps, batch_size)`` ->
``gradient_update(model, n_sequences=batch_size)`` -> ``replay_buffer.sample_sequences(n_sequences, ...)``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING

import torch as th
from stable_baselines3.common.utils import polyak_update

from sb3_core import losses
from sb3_core.augmentation import random_sequence_crop
from sb3_core.buffers import SequenceSamples
from sb3_core.extractor import CoReFeaturesExtractor
from sb3_core.rssm import RSSMSequence

if TYPE_CHECKING:  # the algorithm imports this module
    from sb3_core.core_sac import CoReSAC

#: The authors' entropy-coefficient step (``train.py``, ``configs/dcs/core.yaml``): Adam betas, gradient clip, cap.
AUTHORS_ENT_COEF_BETAS = (0.5, 0.999)
AUTHORS_ENT_COEF_MAX_GRAD_NORM = 1.0
AUTHORS_MAX_LOG_ENT_COEF = 3.0

#: The phases of one update, in order, as :class:`UpdateReport` names them.
PHASES = ("sample", "world_model", "critic", "actor")


@dataclasses.dataclass(frozen=True)
class UpdateReport:
    """What an update observer (``CoReSAC.update_observers``) is told after each update of a training phase.

    :param done: updates finished in this training phase, this one included.
    :param total: updates this training phase makes.
    :param phase_seconds: wall time of each of :data:`PHASES` in this update.
    """

    done: int
    total: int
    phase_seconds: dict[str, float]


#: ``observer(report)``, called after every update; see ``CoReSAC.update_observers``.
UpdateObserver = Callable[[UpdateReport], None]


class PhaseTimer:
    """Wall time per phase of one update (``with timer.phase("critic"): ...``), synchronised on CUDA so the time is
    the phase's own; off (no clock read, no sync) when nobody observes the updates."""

    def __init__(self, device: th.device, enabled: bool = True) -> None:
        self.device, self.enabled = device, enabled
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        if not self.enabled:
            yield
            return
        if self.device.type == "cuda":
            th.cuda.synchronize(self.device)
        start = time.perf_counter()
        yield
        if self.device.type == "cuda":
            th.cuda.synchronize(self.device)
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start

    def take(self) -> dict[str, float]:
        """The times measured since the last ``take`` (and start again from zero)."""
        seconds, self.seconds = self.seconds, {}
        return seconds


def encoder_autocast(precision: str, device: th.device) -> contextlib.AbstractContextManager:
    """The context the pixel encoder runs in: bf16 autocast for ``"bf16"``, else none."""
    if precision == "bf16":
        return th.autocast(device_type=device.type, dtype=th.bfloat16)
    return contextlib.nullcontext()


def pixels(crops: th.Tensor) -> th.Tensor:
    """uint8 crops as floats in [0, 1] (converted once per update, reused by both passes)."""
    return crops.float().div_(255.0)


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
    :param autocast: the context the pixel encoder runs in (:func:`encoder_autocast`).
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


def gradient_update(model: CoReSAC, n_sequences: int, timer: PhaseTimer | None = None) -> dict[str, float]:
    """One gradient update of ``model``: world model (+ critic on Theta), critic, actor, entropy coefficient,
    target critics. Returns the update's metrics (each loss term, gradient norms, health figures).

    :param model: the algorithm, whose options (``critic_model_update``, clip norms, ...) and state it updates.
    :param n_sequences: sequences of ``model.sequence_length`` steps in the batch (CoReSAC's ``batch_size``).
    :param timer: where the phases' wall times go (none: not timed).
    """
    timer = timer or PhaseTimer(model.device, enabled=False)
    policy, extractor = model.policy, model.policy.features_extractor
    model_opt, critic_opt, actor_opt = policy.optimizers()
    objective = losses.WorldModelObjective.from_options(model)
    autocast = encoder_autocast(model.encoder_precision, model.device)
    with timer.phase("sample"):
        batch = model.replay_buffer.sample_sequences(n_sequences, model.sequence_length)
        crops = random_sequence_crop(extractor.images(batch.observations), extractor.crop_size)
    ent_coef = th.exp(model.log_ent_coef.detach()) if model.log_ent_coef is not None else model.ent_coef_tensor
    rewards = batch.rewards.transpose(0, 1)

    with timer.phase("world_model"):
        floats = pixels(crops)
        features, actions, seq = encode_sequences(extractor, batch, floats, autocast)
        terms = objective.terms(policy, features, actions, rewards, crops, seq)
        model_loss = objective.total(terms)
        if model.critic_model_update == "sequential":
            model_opt.zero_grad(set_to_none=True)
            model_loss.backward()
            model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), model.model_max_grad_norm)
            model_opt.step()
            model_opt.zero_grad(set_to_none=True)
            # Re-run encoder and RSSM with the updated weights for the critic (the authors' second pass).
            # The critic needs only [posterior mean, h]: no prior heads (their noise is still drawn).
            features, actions, seq = encode_sequences(extractor, batch, floats, autocast, with_prior=False)

    with timer.phase("critic"):
        latent = extractor.latent(seq.deter, seq.posterior.mean)  # (T, N, S): [posterior mean, h]
        target = losses.td_target(model.actor, model.critic_target, latent, batch, ent_coef, model.gamma)
        mask = batch.transition_mask.transpose(0, 1).reshape(-1)
        critic_input = latent if model.critic_grads_into_model else latent.detach()
        critic_loss = losses.critic_loss(model.critic, critic_input, actions, target, mask)
        critic_opt.zero_grad(set_to_none=True)
        critic_model_grad_norm = None
        if model.critic_model_update == "joint":
            model_opt.zero_grad(set_to_none=True)
            (model_loss + critic_loss).backward()
            model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), model.model_max_grad_norm)
            model_opt.step()
        else:
            critic_loss.backward()  # Theta's share is stepped by the critic optimizer's own Adam, unclipped
            critic_model_grad_norm = _grad_norm(extractor.parameters())
        th.nn.utils.clip_grad_norm_(model.critic.parameters(), model.critic_max_grad_norm)
        critic_opt.step()

    with timer.phase("actor"):
        actor_loss, log_prob = losses.actor_loss(model.actor, model.critic, latent, ent_coef)
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        th.nn.utils.clip_grad_norm_(model.actor.parameters(), model.actor_max_grad_norm)
        actor_opt.step()

        metrics = {name: value.item() for name, value in terms.items()}
        if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
            metrics["ent_coef_loss"] = entropy_coefficient_step(model, log_prob.detach())
        if (model._n_updates + 1) % model.target_update_interval == 0:
            polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)

    if model.representation_loss == "contrastive":
        metrics["contrastive_chance"] = losses.contrastive_chance_level(
            n_sequences, model.sequence_length - 1, model.contrastive_negatives == "same_sequence"
        )
    # World-model health: Theta's gradient by source (the model loss, the critic's own step on Theta when
    # sequential) and how much the encoder features vary across the batch (near 0: a collapsed encoder).
    metrics["model_grad_norm"] = float(model_grad_norm)
    if critic_model_grad_norm is not None:
        metrics["critic_model_grad_norm"] = critic_model_grad_norm
    metrics["feature_std"] = float(features.detach().flatten(0, 1).std(dim=0).mean())
    metrics.update(
        model_loss=model_loss.item(),
        critic_loss=critic_loss.item(),
        actor_loss=actor_loss.item(),
        ent_coef=float(ent_coef.item()),
        inverse_temperature=policy.inverse_temperature.item(),
    )
    return metrics


def entropy_coefficient_step(model: CoReSAC, log_prob: th.Tensor) -> float:
    """One step of ``model``'s log alpha from the actor phase's (detached) log-probabilities; returns the loss.
    ``ent_coef_update="authors"`` clips its gradient to norm 1 and caps log alpha at 3, as their code does."""
    assert model.ent_coef_optimizer is not None and model.log_ent_coef is not None
    loss = losses.ent_coef_loss(model.log_ent_coef, log_prob, float(model.target_entropy), model.ent_coef_update)
    model.ent_coef_optimizer.zero_grad()
    loss.backward()
    if model.ent_coef_update == "authors":
        th.nn.utils.clip_grad_norm_([model.log_ent_coef], AUTHORS_ENT_COEF_MAX_GRAD_NORM)
    model.ent_coef_optimizer.step()
    if model.ent_coef_update == "authors":
        with th.no_grad():
            model.log_ent_coef.clamp_(max=AUTHORS_MAX_LOG_ENT_COEF)
    return loss.item()


def _grad_norm(parameters: Iterable[th.nn.Parameter]) -> float:
    """The global L2 norm of the gradients held by ``parameters`` (those without one count as 0)."""
    norms = [p.grad.detach().norm() for p in parameters if p.grad is not None]
    return float(th.linalg.vector_norm(th.stack(norms))) if norms else 0.0
