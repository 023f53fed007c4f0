"""The vectorised envs of a training run, built as rl_zoo3's ``ExperimentManager.create_envs`` builds them.

Owned here rather than steered: rl_zoo3 reads the seed and the verbosity from the manager, where ours differ per
env (the evaluation env's seed offset, a continuation's ``seed + step``, wrappers listed once), and it unpickles a
resumed run's ``vecnormalize.pkl`` with ``pickle``; here the statistics are read with the allow-list of
:func:`sb3_core.zoo.checkpoint.load_vec_normalize`, as the replay buffer and RNG states are.

The order is rl_zoo3's: ``make_vec_env`` (Monitor, ``env_wrapper``), ``vec_env_wrapper``, normalization,
frame stacking, and channel-first images (``VecTransposeImage``) where the observations are channel-last.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import gymnasium as gym
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack, VecNormalize, VecTransposeImage, is_vecenv_wrapped


@dataclasses.dataclass(frozen=True)
class EnvSettings:
    """What a run's envs are built from (the manager's settings as rl_zoo3 holds them).

    :param env_id: the registered ID.
    :param env_kwargs: keyword arguments of every env.
    :param env_wrapper: rl_zoo3's ``env_wrapper`` (a callable that wraps one env), or ``None``.
    :param vec_env_class: ``DummyVecEnv`` or ``SubprocVecEnv``.
    :param vec_env_kwargs: keyword arguments of the vectorised env.
    :param vec_env_wrapper: rl_zoo3's ``vec_env_wrapper``, or ``None``.
    :param monitor_kwargs: keyword arguments of SB3's ``Monitor``.
    :param normalize_kwargs: ``VecNormalize``'s keyword arguments when the run normalizes, else ``None``.
    :param frame_stack: frames to stack, or ``None``.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    env_wrapper: Any
    vec_env_class: Any
    vec_env_kwargs: dict[str, Any]
    vec_env_wrapper: Any
    monitor_kwargs: dict[str, Any]
    normalize_kwargs: dict[str, Any] | None
    frame_stack: int | None


def build_envs(
    settings: EnvSettings,
    n_envs: int,
    seed: int | None,
    monitor_dir: str | None,
    eval_env: bool,
    normalize_stats: str | os.PathLike | None = None,
    verbose: int = 0,
) -> VecEnv:
    """The vectorised env of a run (see the module docstring for what is built, in which order).

    :param settings: what the envs are built from.
    :param n_envs: number of envs.
    :param seed: the first env's seed (the others ``seed + i``), ``None`` for random.
    :param monitor_dir: where the Monitor files go (``None``: not written).
    :param eval_env: an evaluation env: normalization statistics are used, not updated, and rewards not normalized.
    :param normalize_stats: a resumed run's ``vecnormalize.pkl``, read instead of fresh statistics when it exists.
    :param verbose: print the wrappers added (the training env's; the evaluation env has the same).
    """
    from sb3_core.zoo.checkpoint import load_vec_normalize

    env = make_vec_env(
        functools.partial(_make_env, gym.spec(settings.env_id)),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=settings.env_kwargs,
        monitor_dir=monitor_dir,
        wrapper_class=settings.env_wrapper,
        vec_env_cls=settings.vec_env_class,
        vec_env_kwargs=settings.vec_env_kwargs,
        monitor_kwargs=settings.monitor_kwargs,
    )
    if settings.vec_env_wrapper is not None:
        env = settings.vec_env_wrapper(env)
    if normalize_stats is not None and os.path.exists(normalize_stats):
        print("Loading saved VecNormalize stats")
        env = load_vec_normalize(normalize_stats, env)
        if eval_env:
            env.training, env.norm_reward = False, False
    elif settings.normalize_kwargs is not None:
        kwargs = dict(settings.normalize_kwargs)
        if eval_env:
            kwargs.update(norm_reward=False, training=False)
        if verbose:
            print(f"Normalization activated: {kwargs}" if kwargs else "Normalizing input and reward")
        env = VecNormalize(env, **kwargs)
    if settings.frame_stack is not None:
        env = VecFrameStack(env, settings.frame_stack)
        if verbose:
            print(f"Stacking {settings.frame_stack} frames")
    if not is_vecenv_wrapped(env, VecTransposeImage) and _has_channel_last_images(env.observation_space):
        if verbose:
            print("Wrapping the env in a VecTransposeImage.")
        env = VecTransposeImage(env)
    return env


def _make_env(spec: gym.envs.registration.EnvSpec, **kwargs: Any) -> gym.Env:
    # From the spec, not the ID: subprocess envs then need no registry (an ID from --gym-packages), as in rl_zoo3.
    return spec.make(**kwargs)


def _has_channel_last_images(space: spaces.Space) -> bool:
    """Whether any image of the observation space (a ``Dict``'s too) is channel-last."""
    parts = space.spaces.values() if isinstance(space, spaces.Dict) else [space]
    return any(is_image_space(part) and not is_image_space_channels_first(part) for part in parts)  # type: ignore[arg-type]
