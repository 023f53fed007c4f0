"""One CoReSAC gradient update: world model (with the critic's step on it), critic, actor, entropy coefficient and
target critics, in the authors' order. Mixed into :class:`sb3_core.CoReSAC`, whose ``train()`` calls ``_update``
once per gradient step; the loss pieces are in :mod:`sb3_core.update` and :mod:`sb3_core.losses`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator

import torch as th
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.sac import SAC

from sb3_core import losses, update
from sb3_core.augmentation import random_sequence_crop
from sb3_core.buffers import SequenceSamples
from sb3_core.policies import CoReSACPolicy
from sb3_core.rssm import RSSMSequence
from sb3_core.update import WorldModelObjective

#: The authors' entropy-coefficient step (``train.py``, ``configs/dcs/core.yaml``): Adam betas, gradient clip, cap.
AUTHORS_ENT_COEF_BETAS = (0.5, 0.999)
AUTHORS_ENT_COEF_MAX_GRAD_NORM = 1.0
AUTHORS_MAX_LOG_ENT_COEF = 3.0


def _grad_norm(parameters: Iterator[th.nn.Parameter]) -> float:
    """The global L2 norm of the gradients held by ``parameters`` (those without one count as 0)."""
    norms = [p.grad.detach().norm() for p in parameters if p.grad is not None]
    return float(th.linalg.vector_norm(th.stack(norms))) if norms else 0.0


class CoReUpdateStep(SAC):
    """The update step. A mixin: :class:`sb3_core.CoReSAC` puts it before ``SAC`` in its bases and holds the
    options it reads (``critic_model_update``, the loss options, the clip norms, ``phase_times``)."""

    policy: CoReSACPolicy

    @contextlib.contextmanager
    def _phase(self, name: str) -> Iterator[None]:
        if self.phase_times is None:
            yield
            return
        if self.device.type == "cuda":
            th.cuda.synchronize(self.device)
        start = time.perf_counter()
        yield
        if self.device.type == "cuda":
            th.cuda.synchronize(self.device)
        self.phase_times.setdefault(name, []).append(time.perf_counter() - start)

    def _encoder_autocast(self) -> contextlib.AbstractContextManager:
        if self.encoder_precision == "bf16":
            return th.autocast(device_type=self.device.type, dtype=th.bfloat16)
        return contextlib.nullcontext()

    def _objective(self) -> WorldModelObjective:
        """J_M with the current options."""
        names = [field.name for field in dataclasses.fields(WorldModelObjective)]
        return WorldModelObjective(**{name: getattr(self, name) for name in names})

    def _encode_sequences(
        self, batch: SequenceSamples, pixels: th.Tensor, with_prior: bool = True
    ) -> tuple[th.Tensor, th.Tensor, RSSMSequence]:
        """:func:`sb3_core.update.encode_sequences` with this model's extractor and encoder precision."""
        return update.encode_sequences(
            self.policy.features_extractor, batch, pixels, self._encoder_autocast(), with_prior
        )

    @staticmethod
    def _pixels(crops: th.Tensor) -> th.Tensor:
        """uint8 crops as floats in [0, 1] (converted once per update, reused by both passes)."""
        return crops.float().div_(255.0)

    def _update(self, n_sequences: int) -> dict[str, float]:
        """One gradient update: world model (+ critic), critic, actor, entropy coefficient, target critics."""
        policy, extractor = self.policy, self.policy.features_extractor
        model_opt, critic_opt, actor_opt = policy.optimizers()
        objective = self._objective()
        with self._phase("sample"):
            batch = self.replay_buffer.sample_sequences(n_sequences, self.sequence_length)
            crops = random_sequence_crop(extractor.images(batch.observations), extractor.crop_size)
        ent_coef = th.exp(self.log_ent_coef.detach()) if self.log_ent_coef is not None else self.ent_coef_tensor
        rewards = batch.rewards.transpose(0, 1)

        with self._phase("world_model"):
            pixels = self._pixels(crops)
            features, actions, seq = self._encode_sequences(batch, pixels)
            terms = objective.terms(policy, features, actions, rewards, crops, seq)
            model_loss = objective.total(terms)
            if self.critic_model_update == "sequential":
                model_opt.zero_grad(set_to_none=True)
                model_loss.backward()
                model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), self.model_max_grad_norm)
                model_opt.step()
                model_opt.zero_grad(set_to_none=True)
                # Re-run encoder and RSSM with the updated weights for the critic (the authors' second pass).
                # The critic needs only [posterior mean, h]: no prior heads (their noise is still drawn).
                features, actions, seq = self._encode_sequences(batch, pixels, with_prior=False)

        with self._phase("critic"):
            latent = extractor.latent(seq.deter, seq.posterior.mean)  # (T, N, S): [posterior mean, h]
            target = update.td_target(self.actor, self.critic_target, latent, batch, ent_coef, self.gamma)
            mask = batch.transition_mask.transpose(0, 1).reshape(-1)
            critic_input = latent if self.critic_grads_into_model else latent.detach()
            critic_loss = update.critic_loss(self.critic, critic_input, actions, target, mask)
            critic_opt.zero_grad(set_to_none=True)
            critic_model_grad_norm = None
            if self.critic_model_update == "joint":
                model_opt.zero_grad(set_to_none=True)
                (model_loss + critic_loss).backward()
                model_grad_norm = th.nn.utils.clip_grad_norm_(policy.model_parameters(), self.model_max_grad_norm)
                model_opt.step()
            else:
                critic_loss.backward()  # Theta's share is stepped by the critic optimizer's own Adam, unclipped
                critic_model_grad_norm = _grad_norm(extractor.parameters())
            th.nn.utils.clip_grad_norm_(self.critic.parameters(), self.critic_max_grad_norm)
            critic_opt.step()

        with self._phase("actor"):
            actor_loss, log_prob = update.actor_loss(self.actor, self.critic, latent, ent_coef)
            actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            th.nn.utils.clip_grad_norm_(self.actor.parameters(), self.actor_max_grad_norm)
            actor_opt.step()

            metrics = {name: value.item() for name, value in terms.items()}
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                metrics["ent_coef_loss"] = self._ent_coef_step(log_prob.detach())
            if (self._n_updates + 1) % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)

        if self.representation_loss == "contrastive":
            metrics["contrastive_chance"] = losses.contrastive_chance_level(
                n_sequences, self.sequence_length - 1, self.contrastive_negatives == "same_sequence"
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

    def _ent_coef_step(self, log_prob: th.Tensor) -> float:
        """One step of log alpha from the actor phase's (detached) log-probabilities; returns the loss."""
        assert self.ent_coef_optimizer is not None and self.log_ent_coef is not None
        loss = update.ent_coef_loss(self.log_ent_coef, log_prob, float(self.target_entropy), self.ent_coef_update)
        self.ent_coef_optimizer.zero_grad()
        loss.backward()
        if self.ent_coef_update == "authors":
            th.nn.utils.clip_grad_norm_([self.log_ent_coef], AUTHORS_ENT_COEF_MAX_GRAD_NORM)
        self.ent_coef_optimizer.step()
        if self.ent_coef_update == "authors":
            with th.no_grad():
                self.log_ent_coef.clamp_(max=AUTHORS_MAX_LOG_ENT_COEF)
        return loss.item()
