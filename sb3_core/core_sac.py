"""CoReSAC: CoRe (Srivastava et al., "Robust Robotic Control from Pixels using Contrastive Recurrent State-Space
Models") as a Stable-Baselines3 algorithm, a sibling of SB3's ``SAC`` and sb3-contrib's ``RecurrentPPO``.

Only what is specific to CoRe lives here: its options, their checks, the optimizers' set-up, ``train()`` and the
public ``learn``/``predict``. The per-env rollout latent (three SB3 hooks) is in :mod:`sb3_core.rollouts`, one
gradient update in :mod:`sb3_core.update`, its loss formulas in :mod:`sb3_core.losses`, networks in
:mod:`sb3_core.policies`, the RSSM in :mod:`sb3_core.rssm`, sequence sampling in :mod:`sb3_core.buffers`.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections import defaultdict
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, ConvertCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.sac import SAC

from sb3_core import losses, update
from sb3_core.allocator import keep_freed_memory
from sb3_core.buffers import SequenceReplayBuffer
from sb3_core.errors import OptionError, TrainingDivergedError
from sb3_core.model_file import CheckedLoad
from sb3_core.policies import CoReActor, CoReCritic, CoReSACPolicy, RolloutState
from sb3_core.precision import MIXED_PRECISION_CHOICES, resolve_mixed_precision
from sb3_core.progress import GrowingProgressBarCallback
from sb3_core.rollouts import RecurrentRollouts

SelfCoReSAC = TypeVar("SelfCoReSAC", bound="CoReSAC")


#: Given every option, why one does nothing with them, or ``None`` where it acts.
Idle = Callable[[Mapping[str, Any]], str | None]


@dataclasses.dataclass(frozen=True)
class OptionCheck:
    """What :meth:`CoReSAC.check_options` refuses of one option; its default is the signature's, its meaning the
    docstring's ``:param`` line.

    :param accepted: a valid value, as the error says it (``"one of ('a', 'b')"``, ``"positive"``).
    :param valid: whether a value is valid.
    :param idle: given every option, why this one does nothing, or ``None`` where it acts. An option set away from
        its default where it does nothing is refused, so that no setting is silently lost.
    :param choices: the values of an option that takes one of a few (the docs' options table lists them).
    """

    accepted: str = "any value"
    valid: Callable[[Any], bool] = lambda value: True
    idle: Idle = lambda given: None
    choices: tuple[Any, ...] = ()


def _one_of(*values: Any, idle: Idle = lambda given: None) -> OptionCheck:
    return OptionCheck(f"one of {values}", lambda value: value in values, idle, values)


def _when(test: Callable[[Mapping[str, Any]], bool], why: str) -> Idle:
    """Idle (for ``why``) where ``test`` holds of the options."""
    return lambda given: why if test(given) else None


_UNLESS_CONTRASTIVE = _when(
    lambda given: given["representation_loss"] != "contrastive",
    "representation_loss='reconstruction' has no contrastive term",
)


def _unless_learnt_alpha(given: Mapping[str, Any]) -> str | None:
    learnt = isinstance(given["ent_coef"], str) and given["ent_coef"].startswith("auto")
    return None if learnt else f"ent_coef={given['ent_coef']!r} is fixed, not learnt"


def _unless_sequential_critic_step(given: Mapping[str, Any]) -> str | None:
    if given["critic_model_update"] == "joint":
        return "the joint update steps Theta once, with the model optimizer"
    if not given["critic_grads_into_model"]:
        return "critic_grads_into_model=False gives the critic no step on Theta"
    return None


#: CoReSAC's checked options, one entry each: :meth:`CoReSAC.check_options` (the constructor's check and the CLI's
#: early one) reads nothing else.
OPTION_CHECKS: dict[str, OptionCheck] = {
    "representation_loss": _one_of("contrastive", "reconstruction"),
    "contrastive_from": _one_of("prior", "posterior", idle=_UNLESS_CONTRASTIVE),
    "contrastive_negatives": _one_of("all", "same_sequence", idle=_UNLESS_CONTRASTIVE),
    "reward_loss": _one_of(
        *losses.REWARD_LOSSES,
        idle=_when(lambda given: given["reward_coef"] == 0, "reward_coef=0 drops the reward term"),
    ),
    "inverse_dynamics_loss": _one_of(
        *losses.INVERSE_DYNAMICS_LOSSES,
        idle=_when(lambda given: given["inverse_dynamics_coef"] == 0, "inverse_dynamics_coef=0 drops the term"),
    ),
    "critic_model_update": _one_of("sequential", "joint"),
    "ent_coef_update": _one_of("authors", "sb3", idle=_unless_learnt_alpha),
    "mixed_precision": _one_of(*MIXED_PRECISION_CHOICES),
    "sequence_length": OptionCheck("at least 2 (one transition)", lambda value: value >= 2),
    "update_ratio": OptionCheck("positive", lambda value: value > 0),
    "batch_size": OptionCheck("an integer >= 1 (the number of sequences)", lambda value: value >= 1),
    "kl_balance": OptionCheck(
        "in [0, 1], or None for the paper's plain KL", lambda value: value is None or 0.0 <= value <= 1.0
    ),
    "critic_model_learning_rate": OptionCheck(idle=_unless_sequential_critic_step),
    "reconstruction_coef": OptionCheck(
        idle=_when(
            lambda given: given["representation_loss"] == "contrastive",
            "representation_loss='contrastive' has no reconstruction term",
        )
    ),
    "contrastive_coef": OptionCheck(idle=_UNLESS_CONTRASTIVE),
    "inverse_temperature_learning_rate": OptionCheck(idle=_UNLESS_CONTRASTIVE),
    "ent_coef_learning_rate": OptionCheck(idle=_unless_learnt_alpha),
    "initial_log_ent_coef": OptionCheck(
        idle=_when(
            lambda given: given["ent_coef"] != "auto",
            "only ent_coef='auto' starts from it ('auto_<x>' starts at log x; a number is fixed)",
        )
    ),
}


#: The options that turn CoReSAC's world-model losses into the paper's literal equations (section 2.2): the plain
#: KL of equation 2 with beta = 0.01 and no free nats, squared-error reward, no 0.5 on inverse dynamics. The
#: defaults are the authors' code, which produced the paper's numbers. ``CoReSAC("CnnPolicy", env, **PAPER_EQUATIONS)``.
PAPER_EQUATIONS: dict[str, Any] = dict(
    kl_balance=None, free_nats=0.0, reward_loss="mse", inverse_dynamics_loss="squared"
)


class CoReSAC(CheckedLoad, RecurrentRollouts, SAC):
    """CoRe: SAC on the posterior latent of a contrastively trained recurrent state-space model.

    The defaults compute what the authors' code (apple/ml-core, ``configs/dcs/core.yaml``) computes, update for
    update: the paper's numbers came from it. Per update: sample ``batch_size`` sequences of ``sequence_length``
    steps (from distinct episodes once the buffer holds that many), crop them (one random 84x84 window per sequence),
    run encoder and RSSM, take the world-model step; run encoder and RSSM again with the new weights and take the
    critic step (into Theta too, through the critic's own Adam); then the actor step, the entropy step and the
    Polyak update. Where the paper's equations differ, they are options (``PAPER_EQUATIONS`` sets them all).

    ===========================  =========================  ==============================  ==========================
    what                         paper (section 2.2, app.)  authors' code = default          option
    ===========================  =========================  ==============================  ==========================
    KL term (eq. 2)              plain KL(q||p), beta 0.01  balanced 0.5/0.5 (half the       ``kl_balance=None``
                                                            plain gradient), beta 0.01
    free nats                    none                       1 nat per (t, b) sample, each    ``free_nats=0``
                                                            side of the balance
    reward loss                  squared error              Huber (smooth L1, beta 1)        ``reward_loss="mse"``
    inverse dynamics             sum (a - a_hat)^2          0.5 sum (a - a_hat)^2            ``inverse_dynamics_loss=
                                                                                             "squared"``
    first step of a window       not stated                 h_0 = 0, prior N(0, I), no GRU   (always)
                                                            step; KL, reward, prediction
                                                            start at t = 1
    critic gradient into Theta   yes (one objective)        second encoder/RSSM pass after   ``critic_model_update=
                                                            the model step, Theta stepped    "joint"``
                                                            by the critic's Adam at the
                                                            model lr (3e-4), unclipped
    actor distribution           tanh-Gaussian              mean 5 tanh(mu/5), sample        ``policy_kwargs=dict(
                                                            clamped to +-(1-1e-7), exact     actor_distribution=
                                                            tanh log-determinant             "sb3")``
    actor and alpha losses       not stated                 mean over the T-1 transitions    (always)
    entropy coefficient          alpha_0 = 0.1              log alpha_0 = -2.3; loss         ``ent_coef_update="sb3"``,
                                                            -alpha (H_target + mean log pi), ``initial_log_ent_coef``
                                                            Adam (0.5, 0.999), clip 1,
                                                            log alpha <= 3
    deterministic evaluation     not stated                 tanh(mean) action; filter keeps  ``features_extractor_
                                                            propagating posterior samples    kwargs=dict(propagate_
                                                                                             mean_when_deterministic=
                                                                                             True)``
    proprioception (door)        concatenated               MLP [200]x3, ELU, concatenated   ``features_extractor_
                                                            to the image features: part of   kwargs=dict(vector_
                                                            the contrastive target           encoder_sizes=[])``
    sequence sampling            not stated                 distinct episodes per batch      ``replay_buffer_kwargs=
                                                            once enough are stored           dict(distinct_episodes=
                                                                                             False)``
    crop                         100x100 render, 84 crop    256x256 render, 84 crop          render size of the env
    ===========================  =========================  ==============================  ==========================

    Not from the authors: the joint update (``critic_model_update="joint"``) adds the critic loss to the
    world-model loss on **one** encoder/RSSM pass and takes one Adam step on Theta, clipped at
    ``model_max_grad_norm``: Theta's two gradients share one set of Adam moments and one clip, and the critic sees
    the latent from before the world-model step. It saves one encoder/RSSM forward and backward per update
    (``benchmarks/update_throughput.py --mode joint``). How the two schemes compare in learning is on the results
    pages (``docs/results-first-cpu-table.md``, ``docs/benchmarks.md``, "Learning check"); the default stays the
    authors'.

    :param policy: ``"CnnPolicy"`` (image observations) or ``"MultiInputPolicy"`` (Dict of one image + vectors).
    :param env: the environment (``None`` only when loading).
    :param learning_rate: lr of the world model Theta (3e-4; a schedule scales every lr below by the same factor).
    :param buffer_size: replay capacity in steps (100,000).
    :param learning_starts: steps of uniform random actions before training (1000; the latent is filtered anyway).
    :param batch_size: number of **sequences** per update (32). Each has ``sequence_length`` steps.
    :param tau: Polyak coefficient of the target critics (0.005).
    :param gamma: discount (0.99).
    :param train_freq: collect this much between training phases: one episode, as in the paper (with ``n`` vectorised
        envs, ``(k, "episode")`` collects until ``k * n`` episodes have ended, one each in lock-step envs).
    :param gradient_steps: updates per training phase; ``-1`` means ``update_ratio`` times the steps collected.
    :param action_noise: optional exploration noise added to the policy's actions.
    :param replay_buffer_class: defaults to :class:`SequenceReplayBuffer` (required: sequences are sampled).
    :param replay_buffer_kwargs: extra buffer kwargs (``sequence_length`` is filled in).
    :param optimize_memory_usage: accepted for SB3 compatibility; the sequence buffer stores frames once anyway.
    :param ent_coef: ``"auto"`` (learned, starting at ``exp(initial_log_ent_coef)``), ``"auto_<init>"`` (SB3's
        form: learned from ``init``) or a fixed float.
    :param target_update_interval: Polyak update every this many updates (1).
    :param target_entropy: ``"auto"`` (``-|A|``) or a float.
    :param sequence_length: steps per sampled sequence ``T`` (32).
    :param update_ratio: gradient updates per collected step when ``gradient_steps=-1`` (0.5; fractions carry over).
    :param critic_learning_rate: lr of the Q heads (1e-3).
    :param critic_model_learning_rate: lr of Theta's critic step in the sequential update; ``None`` (default) is
        the model's ``learning_rate`` and follows its schedule, as the authors' critic Adam does (it holds Theta in
        the model Adam's own group dicts, which torch had already filled with lr 3e-4).
    :param actor_learning_rate: lr of the actor (1e-3).
    :param ent_coef_learning_rate: lr of log alpha (1e-3, the authors').
    :param inverse_temperature_learning_rate: lr of the contrastive inverse temperature (2e-3, the authors').
    :param model_max_grad_norm: global grad-norm clip of Theta's world-model step (10).
    :param critic_max_grad_norm: grad-norm clip of the Q heads (100).
    :param actor_max_grad_norm: grad-norm clip of the actor (10).
    :param representation_loss: ``"contrastive"`` (CoRe) or ``"reconstruction"`` (the paper's "Recon" ablation:
        decode the crop's pixels from the posterior state, sum of squared errors).
    :param contrastive_coef: weight of the contrastive loss (1).
    :param reconstruction_coef: weight of the pixel loss in the "Recon" ablation (1).
    :param contrastive_from: decode the predicted encoding from the ``"prior"`` (CoRe) or ``"posterior"`` state.
    :param contrastive_negatives: ``"all"`` (N x (T-1) candidates) or ``"same_sequence"`` (other steps of the same
        sequence only).
    :param kl_coef: beta (0.01).
    :param free_nats: per-sample lower clamp of the KL (1.0, the authors'; 0 turns it off).
    :param kl_balance: share of the KL gradient that moves the posterior (0.5, the authors' ``eta_q``); ``None`` is
        the paper's plain KL (twice the gradient at the same value).
    :param reward_coef: alpha_r (1; 0 removes reward prediction).
    :param reward_loss: ``"huber"`` (authors) or ``"mse"`` (paper).
    :param inverse_dynamics_coef: alpha_a (1; 0 removes inverse dynamics).
    :param inverse_dynamics_loss: ``"half_squared"`` (authors: ``0.5 sum (a - a_hat)^2``) or ``"squared"`` (paper).
    :param critic_grads_into_model: let the critic loss train Theta (paper and authors); ``False`` detaches the
        latent.
    :param critic_model_update: ``"sequential"`` (authors, default) or ``"joint"``, see above.
    :param ent_coef_update: ``"authors"``: loss ``-alpha (H_target + mean log pi)``, Adam betas (0.5, 0.999),
        gradient clip 1, ``log alpha <= 3``; ``"sb3"``: SB3's ``-(log alpha (log pi + H_target)).mean()`` with
        plain Adam.
    :param initial_log_ent_coef: initial log alpha for ``ent_coef="auto"`` (-2.3, the authors').
    :param mixed_precision: ``"auto"`` (default): bf16 autocast of the pixel encoder where the device runs bf16
        natively (a CUDA device with bf16, a CPU with AMX or AVX-512-BF16, as torch reports them), fp32 elsewhere;
        ``verbose=1`` prints the choice. ``"no"``: fp32 everywhere; ``"bf16"``: always autocast the encoder (the
        convolutions, about two thirds of an update's FLOPs); the RSSM, the losses, the contrastive logits and
        every optimizer stay fp32. Emulated bf16 (AVX2-only CPUs) is about 8x slower, which is why ``"auto"`` avoids
        it. The authors' update is matched with ``"no"``.
    :param stats_window_size: episodes averaged for rollout logging.
    :param tensorboard_log: tensorboard log folder.
    :param policy_kwargs: policy keyword arguments (sizes, ``actor_distribution``, ``features_extractor_kwargs``).
    :param verbose: 0 silent, 1 info (including the replay memory estimate), 2 debug.
    :param seed: random seed.
    :param device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
    :param _init_setup_model: build the networks now (``load()`` passes False).

    Per-update observers: append a callable to ``model.update_observers`` and ``train()`` calls it after every
    update with an :class:`sb3_core.update.UpdateReport` (updates done and due in the phase, the wall time of each
    phase: ``sample``, ``world_model``, ``critic``, ``actor``). Phases are timed only while there is an observer.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "CnnPolicy": CoReSACPolicy,
        "MultiInputPolicy": CoReSACPolicy,
    }
    #: The options :meth:`check_options` judges (a tool's own range checks leave them to it).
    checked_options: ClassVar[frozenset[str]] = frozenset(OPTION_CHECKS)
    # SAC's training loop and bookkeeping, with a recurrent world-model policy that is not a SACPolicy: its networks
    # (SAC's _create_aliases copies them here) are CoRe's own.
    policy: CoReSACPolicy  # type: ignore[assignment]
    actor: CoReActor  # type: ignore[assignment]
    critic: CoReCritic  # type: ignore[assignment]
    critic_target: CoReCritic  # type: ignore[assignment]
    replay_buffer: SequenceReplayBuffer

    def __init__(
        self,
        policy: str | type[CoReSACPolicy] = "CnnPolicy",
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 100_000,
        learning_starts: int = 1000,
        batch_size: int = 32,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = (1, "episode"),
        gradient_steps: int = -1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        sequence_length: int = 32,
        update_ratio: float = 0.5,
        critic_learning_rate: float = 1e-3,
        critic_model_learning_rate: float | None = None,
        actor_learning_rate: float = 1e-3,
        ent_coef_learning_rate: float = 1e-3,
        inverse_temperature_learning_rate: float = 2e-3,
        model_max_grad_norm: float = 10.0,
        critic_max_grad_norm: float = 100.0,
        actor_max_grad_norm: float = 10.0,
        representation_loss: str = "contrastive",
        contrastive_coef: float = 1.0,
        reconstruction_coef: float = 1.0,
        contrastive_from: str = "prior",
        contrastive_negatives: str = "all",
        kl_coef: float = 0.01,
        free_nats: float = 1.0,
        kl_balance: float | None = 0.5,
        reward_coef: float = 1.0,
        reward_loss: str = "huber",
        inverse_dynamics_coef: float = 1.0,
        inverse_dynamics_loss: str = "half_squared",
        critic_grads_into_model: bool = True,
        critic_model_update: str = "sequential",
        ent_coef_update: str = "authors",
        initial_log_ent_coef: float = -2.3,
        mixed_precision: str = "auto",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        if replay_buffer_class is not None and not issubclass(replay_buffer_class, SequenceReplayBuffer):
            raise TypeError(
                "CoReSAC samples sequences: replay_buffer_class must subclass SequenceReplayBuffer, "
                f"got {replay_buffer_class}"
            )
        super().__init__(
            policy,  # type: ignore[arg-type]  # a CoReSACPolicy, not a SACPolicy (see the class attributes above)
            env,  # type: ignore[arg-type]  # None where load() builds the model first, as SB3's own load does
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class or SequenceReplayBuffer,
            replay_buffer_kwargs=dict(replay_buffer_kwargs or {}),
            optimize_memory_usage=optimize_memory_usage,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.sequence_length = sequence_length
        self.update_ratio = update_ratio
        self.critic_learning_rate = critic_learning_rate
        self.critic_model_learning_rate = critic_model_learning_rate
        self.actor_learning_rate = actor_learning_rate
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self.inverse_temperature_learning_rate = inverse_temperature_learning_rate
        self.model_max_grad_norm = model_max_grad_norm
        self.critic_max_grad_norm = critic_max_grad_norm
        self.actor_max_grad_norm = actor_max_grad_norm
        self.representation_loss = representation_loss
        self.contrastive_coef = contrastive_coef
        self.reconstruction_coef = reconstruction_coef
        self.contrastive_from = contrastive_from
        self.contrastive_negatives = contrastive_negatives
        self.kl_coef = kl_coef
        self.free_nats = free_nats
        self.kl_balance = kl_balance
        self.reward_coef = reward_coef
        self.reward_loss = reward_loss
        self.inverse_dynamics_coef = inverse_dynamics_coef
        self.inverse_dynamics_loss = inverse_dynamics_loss
        self.critic_grads_into_model = critic_grads_into_model
        self.critic_model_update = critic_model_update
        self.ent_coef_update = ent_coef_update
        self.initial_log_ent_coef = initial_log_ent_coef
        self.mixed_precision = mixed_precision
        self._check_options()
        # Fraction of an update carried between training phases when update_ratio * steps is not an integer.
        self._update_carry = 0.0
        #: Updates of a training phase that an interrupt (Ctrl-C, SIGTERM) cut short, run at the start of the next
        #: phase (also after save and load), so a stopped and resumed run makes as many updates as one that was not.
        self._pending_updates = 0
        self._last_latent: RolloutState | None = None
        #: Called after every update with an :class:`sb3_core.update.UpdateReport` (progress displays, timers).
        self.update_observers: list[update.UpdateObserver] = []
        if _init_setup_model:
            self._setup_model()

    def _get_policy_from_name(self, policy_name: str) -> type[BasePolicy]:
        if policy_name not in self.policy_aliases:
            raise ValueError(
                f"CoReSAC has no policy {policy_name!r}: valid policies are {sorted(self.policy_aliases)}. CoRe learns "
                "from pixels: use 'CnnPolicy' for image observations, 'MultiInputPolicy' for a Dict of one image and "
                "vectors (for state-only observations use SB3's SAC)."
            )
        return self.policy_aliases[policy_name]

    def _check_options(self) -> None:
        names = inspect.signature(type(self).__init__).parameters
        self.check_options({name: getattr(self, name) for name in names if hasattr(self, name)})

    @classmethod
    def check_options(cls, options: Mapping[str, Any]) -> None:
        """Check CoReSAC's options as its constructor does, before anything is built; options absent from
        ``options`` take their defaults. The constructor calls it, and so does the CLI's early check of a config.
        Each option's check is its entry of :data:`OPTION_CHECKS`.

        :param options: keyword arguments of the constructor (others are ignored).
        :raises sb3_core.errors.OptionError: naming the first option whose value is not accepted, or that would do
            nothing.
        """
        defaults = {
            name: p.default
            for name, p in inspect.signature(cls.__init__).parameters.items()
            if p.default is not inspect.Parameter.empty
        }
        given = {**defaults, **options}
        for name, check in OPTION_CHECKS.items():
            if not check.valid(given[name]):
                raise OptionError(name, f"{name} must be {check.accepted}, got {given[name]!r}")
        for name, check in OPTION_CHECKS.items():
            why = check.idle(given)
            if why is not None and given[name] != defaults[name]:
                raise OptionError(
                    name,
                    f"{name}={given[name]!r} would do nothing: {why}; leave it at its default "
                    f"({defaults[name]!r}) or change the option that turns it off",
                )

    # ------------------------------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        self.replay_buffer_kwargs.setdefault("sequence_length", self.sequence_length)
        self.policy_kwargs["pixel_decoder"] = self.representation_loss == "reconstruction"
        # OffPolicyAlgorithm adds use_sde for SAC's policies; gSDE does not apply to CoReSAC's actor.
        if self.policy_kwargs.pop("use_sde", False):
            raise ValueError("CoReSAC does not support gSDE (use_sde=True)")
        if self.device.type == "cpu":
            keep_freed_memory()  # updates reuse their large buffers instead of page-faulting them in (allocator.py)
        super()._setup_model()
        if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
            if self.ent_coef == "auto":
                with th.no_grad():
                    self.log_ent_coef.fill_(self.initial_log_ent_coef)
            lr = self.ent_coef_learning_rate
            betas = update.AUTHORS_ENT_COEF_BETAS if self.ent_coef_update == "authors" else (0.9, 0.999)
            self.ent_coef_optimizer = th.optim.Adam(
                [{"params": [self.log_ent_coef], "lr": lr, "base_lr": lr}], betas=betas
            )
        sequential = self.critic_grads_into_model and self.critic_model_update == "sequential"
        self.policy.build_optimizers(
            model_lr=self.lr_schedule(1.0),
            critic_lr=self.critic_learning_rate,
            actor_lr=self.actor_learning_rate,
            inverse_temperature_lr=self.inverse_temperature_learning_rate,
            critic_model_lr=self._critic_model_lr() if sequential else None,
        )
        # The precision the encoder trains in here ("auto" depends on this machine, so it is resolved, not saved).
        self.encoder_precision, reason = resolve_mixed_precision(self.mixed_precision, self.device)
        #: The one-line reason for ``encoder_precision`` (progress displays show it before the first step).
        self.precision_reason = reason
        if self.verbose >= 1:
            print(self.replay_buffer.memory_summary())
            print(f"CoReSAC: {reason}")

    def _critic_model_lr(self) -> float:
        """lr of Theta's critic step in the sequential update: the model's lr unless set.

        The authors' critic Adam is built from the very param-group dicts of their model Adam, after it, and torch
        writes an optimizer's defaults into the group dicts it is given; so those groups reach the critic Adam with
        the model's lr (3e-4) already in them, and their critic step moves Theta at 3e-4, not at lr_critic.
        """
        if self.critic_model_learning_rate is None:
            return self.lr_schedule(1.0)
        return self.critic_model_learning_rate

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.model_optimizer", "policy.critic_optimizer", "policy.actor_optimizer"]
        if self.ent_coef_optimizer is not None:
            return [*state_dicts, "ent_coef_optimizer"], ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "_last_latent",
            "update_observers",
            "encoder_precision",
            "precision_reason",
        ]

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """Scale every param group's own lr by the schedule's progress (SB3's version would set them all equal)."""
        progress_lr = self.lr_schedule(self._current_progress_remaining)
        initial_lr = self.lr_schedule(1.0)
        ratio = progress_lr / initial_lr if initial_lr else 1.0
        self.logger.record("train/learning_rate", progress_lr)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            for group in optimizer.param_groups:
                group["lr"] = group.get("base_lr", group["lr"]) * ratio

    # ------------------------------------------------------------------------------------------ training
    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        """Run the updates of one training phase; ``batch_size`` is the number of sequences."""
        self.policy.set_training_mode(True)
        optimizers = self.policy.optimizers()
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        if self.gradient_steps < 0:
            # learn() passes the steps collected; CoRe takes update_ratio updates per step.
            total = self.update_ratio * gradient_steps + self._update_carry
            gradient_steps = int(total)
            self._update_carry = total - gradient_steps
        gradient_steps += self._pending_updates
        self._pending_updates = 0
        metrics: dict[str, list[float]] = defaultdict(list)
        completed = 0
        timer = update.PhaseTimer(self.device, enabled=bool(self.update_observers))
        try:
            for done in range(1, gradient_steps + 1):
                for key, value in self._gradient_update(batch_size, timer).items():
                    if not math.isfinite(value):
                        # Stop at the first non-finite value: every later update would only spread it.
                        raise TrainingDivergedError(
                            f"CoReSAC: train/{key} is {value} at update {self._n_updates + 1} (agent step "
                            f"{self.num_timesteps}): training diverged (learning rates too high, or non-finite "
                            "observations or rewards)"
                        )
                    metrics[key].append(value)
                self._n_updates += 1
                completed = done
                if self.update_observers:
                    report = update.UpdateReport(done, gradient_steps, timer.take())
                    for observer in list(self.update_observers):
                        observer(report)
        except KeyboardInterrupt:
            # An interrupted update is made again in full (its optimizer steps may be half done), with the rest.
            self._pending_updates = gradient_steps - completed
            raise
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in metrics.items():
            self.logger.record(f"train/{key}", float(np.mean(values)))

    def _gradient_update(self, n_sequences: int, timer: update.PhaseTimer | None = None) -> dict[str, float]:
        """One update (:func:`sb3_core.update.gradient_update`) with this model's networks, buffer and options."""
        settings = update.UpdateSettings(
            objective=self._world_model_objective(),
            sequence_length=self.sequence_length,
            critic_model_update=self.critic_model_update,
            critic_grads_into_model=self.critic_grads_into_model,
            model_max_grad_norm=self.model_max_grad_norm,
            critic_max_grad_norm=self.critic_max_grad_norm,
            actor_max_grad_norm=self.actor_max_grad_norm,
            gamma=self.gamma,
            tau=self.tau,
            encoder_precision=self.encoder_precision,
        )
        update_targets = (self._n_updates + 1) % self.target_update_interval == 0
        return update.gradient_update(
            self.policy, self.replay_buffer, settings, self._entropy_coefficient(), n_sequences, update_targets, timer
        )

    def _world_model_objective(self) -> losses.WorldModelObjective:
        """J_M with this model's options."""
        return losses.WorldModelObjective(
            kl_coef=self.kl_coef,
            free_nats=self.free_nats,
            kl_balance=self.kl_balance,
            representation_loss=self.representation_loss,
            contrastive_coef=self.contrastive_coef,
            reconstruction_coef=self.reconstruction_coef,
            contrastive_from=self.contrastive_from,
            contrastive_negatives=self.contrastive_negatives,
            reward_coef=self.reward_coef,
            reward_loss=self.reward_loss,
            inverse_dynamics_coef=self.inverse_dynamics_coef,
            inverse_dynamics_loss=self.inverse_dynamics_loss,
        )

    def _entropy_coefficient(self) -> update.EntropyCoefficient:
        """SAC's alpha as the update steps it: learnt (``log_ent_coef``, ``ent_coef_optimizer``) or fixed."""
        return update.EntropyCoefficient(
            log_value=self.log_ent_coef,
            optimizer=self.ent_coef_optimizer,
            fixed=None if self.log_ent_coef is not None else self.ent_coef_tensor,
            target_entropy=float(self.target_entropy),
            update=self.ent_coef_update,
        )

    def learn(
        self: SelfCoReSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "CoReSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfCoReSAC:
        """SB3's ``learn``, collecting one episode per env between training phases (``train_freq``).

        Collection stops only at an episode's end, so training runs past ``total_timesteps`` to the end of the
        episode in progress: ``learn(300)`` on 500-step episodes ends at ``num_timesteps == 500``. The progress
        bar's total grows to the count really collected (``500/500``, not SB3's ``500/300``).

        :param total_timesteps: agent steps to collect at least (more with ``reset_num_timesteps=False``: SB3 adds
            them to the steps already taken).
        :param callback: called at every step (SB3's ``BaseCallback``, a list of them, or a function).
        :param log_interval: episodes between two logger dumps.
        :param tb_log_name: the TensorBoard run name.
        :param reset_num_timesteps: restart the step counter (``False`` continues a run, e.g. after ``load``).
        :param progress_bar: show a bar of agent steps (needs ``rich``; SB3's ``[extra]``).
        :return: the trained model.
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        # SB3's bar has a fixed total, which episodic collection overshoots: add one that grows instead.
        if progress_bar:
            callbacks = callback if isinstance(callback, list) else [] if callback is None else [callback]
            bar = GrowingProgressBarCallback()
            callback = [c if isinstance(c, BaseCallback) else ConvertCallback(c) for c in callbacks] + [bar]
        return super()._init_callback(callback, progress_bar=False)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Action and next recurrent state (see :meth:`sb3_core.policies.CoReSACPolicy.predict`).

        ``deterministic=True`` takes ``tanh`` of the actor's mean, but the filter still propagates a *sampled*
        posterior state, as the authors' evaluation does (``propagate_mean_when_deterministic=True`` in
        ``features_extractor_kwargs`` propagates its mean instead). Two calls on the same observations therefore
        give different actions unless torch's global RNG is seeded the same before each (``th.manual_seed`` or
        SB3's ``set_random_seed``; ``sb3_core.zoo.evaluate --seed S`` does so).

        :param observation: one observation or a batch (HWC or CHW images).
        :param state: ``(h, s, previous scaled action)`` as returned by the last call; ``None`` starts an episode.
        :param episode_start: per-env flags; where true the state is not used (a new episode).
        :param deterministic: the actor's mean action instead of a sample (the posterior is still sampled).
        :return: actions and the new state.
        """
        return super().predict(observation, state, episode_start, deterministic)
