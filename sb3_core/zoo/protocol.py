"""The paper's training and evaluation protocol as numbers: one table the configs, ``plot`` and ``evaluate`` share.

CoRe (Srivastava et al.) reports every result at 500K **environment** steps, i.e. physics control steps of the
underlying MuJoCo task. rl_zoo3 and Stable-Baselines3 count **agent** steps (one ``env.step`` call, which repeats
the action ``action_repeat`` times), so every conversion between the two goes through :func:`action_repeat`.
"""

from __future__ import annotations

from typing import Any

#: Training budget of every paper result, in environment (physics) steps.
PAPER_ENV_STEPS = 500_000

#: Evaluate every this many environment steps during training (the reference validates every 10 episodes of
#: 1000 physics steps).
EVAL_EVERY_ENV_STEPS = 10_000

#: Episodes per evaluation during training. The paper reports 100 episodes per checkpoint; that many during
#: training would cost 10x the training steps, so the final number comes from ``sb3_core.zoo.evaluate -n 100``.
TRAIN_EVAL_EPISODES = 10

#: Episodes per checkpoint in the paper's reported numbers (``sb3_core.zoo.evaluate`` default).
PAPER_EVAL_EPISODES = 100

#: Save a resumable checkpoint (model, optimizers, replay buffer, RNG states) every this many environment steps.
CHECKPOINT_EVERY_ENV_STEPS = 50_000

#: Evaluation environments are seeded ``seed + EVAL_SEED_OFFSET`` so they never replay a training episode.
EVAL_SEED_OFFSET = 1_000_000

#: The DCS video split used for evaluation (held-out DAVIS backgrounds).
EVAL_SPLIT = "validation"


def action_repeat(env_id: str, env_kwargs: dict[str, Any] | None = None) -> int:
    """Physics steps per agent step for a registered ID.

    :param env_id: a registered ID, e.g. ``DCS/cartpole-swingup-clean-v0``.
    :param env_kwargs: the kwargs the env was made with; an explicit ``action_repeat`` there wins.
    :return: the task's action repeat for DCS IDs (CoRe appendix A), 1 for every other ID (the Robosuite door task
        runs one controller step per agent step).
    """
    if env_kwargs and env_kwargs.get("action_repeat"):
        return int(env_kwargs["action_repeat"])
    import distracting_envs

    try:
        return distracting_envs.env_info(env_id).action_repeat
    except KeyError:  # an ID from another package: one agent step is one environment step
        return 1


def env_steps_to_agent_steps(env_steps: int, env_id: str, env_kwargs: dict[str, Any] | None = None) -> int:
    """Convert a budget in environment (physics) steps to the agent steps rl_zoo3 counts.

    :param env_steps: number of physics control steps.
    :param env_id: a registered ID.
    :param env_kwargs: the env's kwargs (for an explicit ``action_repeat``).
    :return: ``env_steps // action_repeat``.
    """
    return env_steps // action_repeat(env_id, env_kwargs)
