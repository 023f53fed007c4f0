"""The ID grammar of every registered environment, built from the task, difficulty and door tables.

``DCS/{domain}-{task}-clean-v0``,
``DCS/{domain}-{task}-{static|dynamic}-{easy|medium|hard}-v0`` (all three distractions) and
``DCS/{domain}-{task}-{static|dynamic}-{background|camera|color}-{easy|medium|hard}-v0`` (one distraction);
``Robosuite/door-{panda|jaco}-{clean|color-lighting|color-lighting-camera}[-pixels]-v0``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym

from distracting_envs.dcs.difficulty import DIFFICULTIES
from distracting_envs.dcs.tasks import EPISODE_PHYSICS_STEPS, TASKS
from distracting_envs.robosuite.settings import DOOR_HORIZON, DOOR_SETTINGS, ROBOTS

# Functions rather than the classes, so that render_mode="human" gets a HumanRendering window (distracting_envs.human).
DCS_ENTRY_POINT = "distracting_envs.dcs.env:make_dcs_env"
DOOR_ENTRY_POINT = "distracting_envs.robosuite.door:make_door_env"

#: Distraction types, in the suite's wrapper order (inner to outer).
DISTRACTION_TYPES = ("background", "camera", "color")
MODES = ("static", "dynamic")


@dataclasses.dataclass(frozen=True)
class RegisteredEnv:
    """One registered ID and the constructor kwargs it stands for."""

    id: str
    entry_point: str
    kwargs: dict[str, Any]
    #: The family the ID belongs to ("dcs" or "robosuite"), e.g. for configs.
    family: str

    @property
    def action_repeat(self) -> int:
        """Physics (environment) steps per agent step: the DCS task's (CoRe appendix A), 1 for the door task."""
        if self.family == "dcs":
            return TASKS[f"{self.kwargs['domain']}-{self.kwargs['task']}"].action_repeat
        return 1

    @property
    def episode_agent_steps(self) -> int:
        """Agent steps (``env.step`` calls) per episode with the ID's defaults."""
        if self.family == "dcs":
            return EPISODE_PHYSICS_STEPS // self.action_repeat
        return DOOR_HORIZON


def dcs_envs() -> list[RegisteredEnv]:
    """Every DCS ID (150) with its kwargs, in a stable order."""
    entries = []
    for task in TASKS.values():
        base = {"domain": task.domain, "task": task.task}

        def add(suffix: str, **kwargs: Any) -> None:
            entries.append(
                RegisteredEnv(f"DCS/{task.name}-{suffix}-v0", DCS_ENTRY_POINT, {**base, **kwargs}, family="dcs")
            )

        add("clean", distractions=())
        for mode in MODES:
            for difficulty in DIFFICULTIES:
                add(
                    f"{mode}-{difficulty}",
                    distractions=DISTRACTION_TYPES,
                    difficulty=difficulty,
                    dynamic=mode == "dynamic",
                )
            for kind in DISTRACTION_TYPES:
                for difficulty in DIFFICULTIES:
                    add(
                        f"{mode}-{kind}-{difficulty}",
                        distractions=(kind,),
                        difficulty=difficulty,
                        dynamic=mode == "dynamic",
                    )
    return entries


def door_envs() -> list[RegisteredEnv]:
    """Every Robosuite door ID (12) with its kwargs."""
    entries = []
    for arm, robot in ROBOTS.items():
        for setting in DOOR_SETTINGS.values():
            for pixels_only in (False, True):
                suffix = "-pixels" if pixels_only else ""
                entries.append(
                    RegisteredEnv(
                        f"Robosuite/door-{arm}-{setting.name}{suffix}-v0",
                        DOOR_ENTRY_POINT,
                        {
                            "robot": robot,
                            "randomize_color_lighting": setting.color_lighting,
                            "randomize_camera": setting.camera,
                            "pixels_only": pixels_only,
                        },
                        family="robosuite",
                    )
                )
    return entries


def all_envs() -> list[RegisteredEnv]:
    """Every ID this package registers."""
    return dcs_envs() + door_envs()


def env_info(env_id: str) -> RegisteredEnv:
    """The registered entry of ``env_id``: its kwargs, family, ``action_repeat`` and ``episode_agent_steps``.

    :raises KeyError: for an ID this package does not register, with the closest IDs.
    """
    entries = {entry.id: entry for entry in all_envs()}
    if env_id not in entries:
        import difflib

        close = difflib.get_close_matches(env_id, list(entries), n=3)
        raise KeyError(f"{env_id!r} is not a distracting_envs ID" + (f"; did you mean {close}?" if close else ""))
    return entries[env_id]


def list_ids() -> list[str]:
    """Every ID this package registers, DCS first."""
    return [entry.id for entry in all_envs()]


def register_all() -> None:
    """Register every ID with Gymnasium (idempotent: IDs already registered are left alone)."""
    for entry in all_envs():
        if entry.id in gym.registry:
            continue
        # No max_episode_steps: the envs end their own episodes with truncated=True (one source of truth).
        gym.register(id=entry.id, entry_point=entry.entry_point, kwargs=dict(entry.kwargs))
