"""One CoReSAC gradient update, in the authors' order: world model (with the critic's step on it), critic, actor,
entropy coefficient and target critics.

:meth:`sb3_core.CoReSAC.train` calls :func:`gradient_update` once per gradient step (``CoReSAC._gradient_update``
gathers its inputs). This module decides what is computed, in which order, and which optimizer steps what; the
formulas are in :mod:`sb3_core.losses`. The path of the batch: ``CoReSAC(batch_size=...)`` -> ``SAC.batch_size``
-> ``train(gradient_steps, batch_size)`` -> ``gradient_update(..., n_sequences=batch_size)`` ->
``replay_buffer.sample_sequences(n_sequences, ...)``.

An update is given what it uses (the policy, the buffer, :class:`UpdateSettings`, :class:`EntropyCoefficient`), not
the algorithm: this module imports none of ``CoReSAC``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterable, Iterator

import torch as th
from stable_baselines3.common.utils import polyak_update

from sb3_core import losses
from sb3_core.augmentation import random_sequence_crop
from sb3_core.buffers import SequenceReplayBuffer, SequenceSamples
from sb3_core.extractor import CoReFeaturesExtractor
from sb3_core.policies import CoReSACPolicy
from sb3_core.rssm import RSSMSequence

#: The authors' entropy-coefficient step (``train.py``, ``configs/dcs/core.yaml``): Adam betas, gradient clip, cap.
AUTHORS_ENT_COEF_BETAS = (0.5, 0.999)
AUTHORS_ENT_COEF_MAX_GRAD_NORM = 1.0
AUTHORS_MAX_LOG_ENT_COEF = 3.0

#: The phases of one update, in order, as :class:`UpdateReport` names them.
PHASES = ("sample", "world_model", "critic", "actor")


@dataclasses.dataclass(frozen=True)
class UpdateSettings:
    """The options one update reads (``CoReSAC``'s of the same names, where its docstring describes them).

    :param objective: J_M, the world-model loss.
    :param sequence_length: steps per sampled sequence.
    :param critic_model_update: ``"sequential"`` or ``"joint"``.
    :param critic_grads_into_model: whether the critic loss trains Theta.
    :param model_max_grad_norm: clip of Theta's world-model step.
    :param critic_max_grad_norm: clip of the Q heads.
    :param actor_max_grad_norm: clip of the actor.
    :param gamma: discount.
    :param tau: Polyak coefficient of the target critics.
    :param encoder_precision: ``"bf16"`` or ``"no"``, as resolved for the device (:mod:`sb3_core.precision`).
    """

    objective: losses.WorldModelObjective
    sequence_length: int
    critic_model_update: str
    critic_grads_into_model: bool
    model_max_grad_norm: float
    critic_max_grad_norm: float
    actor_max_grad_norm: float
    gamma: float
    tau: float
    encoder_precision: str


@dataclasses.dataclass(frozen=True)
class EntropyCoefficient:
    """SAC's alpha: learnt (``log_value`` and its ``optimizer``, SB3's ``log_ent_coef`` and ``ent_coef_optimizer``)
    or ``fixed`` (SB3's ``ent_coef_tensor``).

    :param target_entropy: H_target of the entropy step.
    :param update: ``"authors"`` or ``"sb3"``, the form of the entropy step (``CoReSAC``'s ``ent_coef_update``).
    """

    log_value: th.Tensor | None
    optimizer: th.optim.Optimizer | None
    fixed: th.Tensor | None
    target_entropy: float
    update: str

    @property
    def learnt(self) -> bool:
        return self.log_value is not None and self.optimizer is not None

    def value(self) -> th.Tensor:
        """alpha for this update's losses (no gradient into log alpha)."""
        if self.log_value is not None:
            return th.exp(self.log_value.detach())
        assert self.fixed is not None, "alpha is either learnt or fixed"
        return self.fixed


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


def gradient_update(
    policy: CoReSACPolicy,
    replay_buffer: SequenceReplayBuffer,
    settings: UpdateSettings,
    alpha: EntropyCoefficient,
    n_sequences: int,
    update_targets: bool,
    timer: PhaseTimer | None = None,
) -> dict[str, float]:
    """One gradient update: world model (+ critic on Theta), critic, actor, entropy coefficient, target critics.
    Returns the update's metrics (each loss term, gradient norms, health figures).

    :param policy: the networks and their optimizers, updated in place.
    :param replay_buffer: where the batch is sampled.
    :param settings: the options the update reads.
    :param alpha: the entropy coefficient (stepped here when learnt).
    :param n_sequences: sequences of ``settings.sequence_length`` steps in the batch (CoReSAC's ``batch_size``).
    :param update_targets: Polyak-update the target critics after this update (``target_update_interval``).
    :param timer: where the phases' wall times go (none: not timed).
    """
    device = policy.device
    timer = timer or PhaseTimer(device, enabled=False)
    extractor, objective = policy.features_extractor, settings.objective
    model_opt, critic_opt, actor_opt = policy.optimizers()
    autocast = encoder_autocast(settings.encoder_precision, device)
    with timer.phase("sample"):
        batch = replay_buffer.sample_sequences(n_sequences, settings.sequence_length)
        crops = random_sequence_crop(extractor.images(batch.observations), extractor.crop_size)
    ent_coef = alpha.value()
    rewards = batch.rewards.transpose(0, 1)

    with timer.phase("world_model"):
        floats = pixels(crops)
        features, actions, seq = encode_sequences(extractor, batch, floats, autocast)
        # How much the encoder features vary across the batch (near 0: a collapsed encoder), on the world-model
        # pass in both schemes.
        feature_std = features.detach().flatten(0, 1).std(dim=0).mean()
        terms = objective.terms(policy, features, actions, rewards, crops, seq)
        model_loss = objective.total(terms)
        if settings.critic_model_update == "sequential":
            model_opt.zero_grad(set_to_none=True)
            model_loss.backward()
            model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), settings.model_max_grad_norm)
            model_opt.step()
            model_opt.zero_grad(set_to_none=True)
            # Re-run encoder and RSSM with the updated weights for the critic (the authors' second pass).
            # The critic needs only [posterior mean, h]: no prior heads (their noise is still drawn).
            _, actions, seq = encode_sequences(extractor, batch, floats, autocast, with_prior=False)

    with timer.phase("critic"):
        latent = extractor.latent(seq.deter, seq.posterior.mean)  # (T, N, S): [posterior mean, h]
        target = losses.td_target(policy.actor, policy.critic_target, latent, batch, ent_coef, settings.gamma)
        mask = batch.transition_mask.transpose(0, 1).reshape(-1)
        critic_input = latent if settings.critic_grads_into_model else latent.detach()
        critic_loss = losses.critic_loss(policy.critic, critic_input, actions, target, mask)
        critic_opt.zero_grad(set_to_none=True)
        critic_model_grad_norm = None
        if settings.critic_model_update == "joint":
            model_opt.zero_grad(set_to_none=True)
            (model_loss + critic_loss).backward()
            model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), settings.model_max_grad_norm)
            model_opt.step()
        else:
            critic_loss.backward()  # Theta's share is stepped by the critic optimizer's own Adam, unclipped
            critic_model_grad_norm = _grad_norm(extractor.parameters())
        th.nn.utils.clip_grad_norm_(policy.critic.parameters(), settings.critic_max_grad_norm)
        critic_opt.step()

    with timer.phase("actor"):
        actor_loss, log_prob = losses.actor_loss(policy.actor, policy.critic, latent, ent_coef)
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        th.nn.utils.clip_grad_norm_(policy.actor.parameters(), settings.actor_max_grad_norm)
        actor_opt.step()

        metrics = {name: value.item() for name, value in terms.items()}
        if alpha.learnt:
            metrics["ent_coef_loss"] = entropy_coefficient_step(alpha, log_prob.detach())
        if update_targets:
            polyak_update(policy.critic.parameters(), policy.critic_target.parameters(), settings.tau)

    if objective.representation_loss == "contrastive":
        metrics["contrastive_chance"] = losses.contrastive_chance_level(
            n_sequences, settings.sequence_length - 1, objective.contrastive_negatives == "same_sequence"
        )
    # World-model health: Theta's gradient by source (the model loss, the critic's own step on Theta when
    # sequential) and the spread of the encoder features.
    metrics["model_grad_norm"] = float(model_grad_norm)
    if critic_model_grad_norm is not None:
        metrics["critic_model_grad_norm"] = critic_model_grad_norm
    metrics["feature_std"] = float(feature_std)
    metrics.update(
        model_loss=model_loss.item(),
        critic_loss=critic_loss.item(),
        actor_loss=actor_loss.item(),
        ent_coef=float(ent_coef.item()),
        inverse_temperature=policy.inverse_temperature.item(),
    )
    return metrics


def entropy_coefficient_step(alpha: EntropyCoefficient, log_prob: th.Tensor) -> float:
    """One step of a learnt log alpha from the actor phase's (detached) log-probabilities; returns the loss.
    ``update="authors"`` clips its gradient to norm 1 and caps log alpha at 3, as their code does."""
    assert alpha.log_value is not None and alpha.optimizer is not None, "a fixed alpha takes no step"
    loss = losses.ent_coef_loss(alpha.log_value, log_prob, alpha.target_entropy, alpha.update)
    alpha.optimizer.zero_grad()
    loss.backward()
    if alpha.update == "authors":
        th.nn.utils.clip_grad_norm_([alpha.log_value], AUTHORS_ENT_COEF_MAX_GRAD_NORM)
    alpha.optimizer.step()
    if alpha.update == "authors":
        with th.no_grad():
            alpha.log_value.clamp_(max=AUTHORS_MAX_LOG_ENT_COEF)
    return loss.item()


def _grad_norm(parameters: Iterable[th.nn.Parameter]) -> float:
    """The global L2 norm of the gradients held by ``parameters`` (those without one count as 0)."""
    norms = [p.grad.detach().norm() for p in parameters if p.grad is not None]
    return float(th.linalg.vector_norm(th.stack(norms))) if norms else 0.0
