"""The six tasks of the Distracting Control Suite: the single table every DCS ID, action repeat and camera comes from."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class DCSTask:
    """One dm_control task as the Distracting Control Suite and CoRe use it.

    :param domain: dm_control suite domain name.
    :param task: dm_control task name.
    :param action_repeat: physics control steps per agent step (CoRe paper, appendix A).
    :param camera_id: camera rendered for observations (DCS renders camera 0; quadruped 2, see ``DOMAIN_CAMERA_IDS``).
    :param ground_plane_alpha: alpha of the ``grid`` material set by the background distraction
        (DCS: reacher 0, walker and cheetah opaque, every other domain 0.3).
    """

    domain: str
    task: str
    action_repeat: int
    camera_id: int = 0
    ground_plane_alpha: float = 0.3

    @property
    def name(self) -> str:
        """The ``{domain}-{task}`` part of a registered ID."""
        return f"{self.domain}-{self.task}"


#: The suite's tasks, keyed by ``{domain}-{task}``. Action repeats: CoRe paper, table of hyperparameters.
TASKS: dict[str, DCSTask] = {
    t.name: t
    for t in (
        DCSTask("ball_in_cup", "catch", action_repeat=4),
        DCSTask("cartpole", "swingup", action_repeat=8),
        DCSTask("cheetah", "run", action_repeat=4, ground_plane_alpha=1.0),
        DCSTask("finger", "spin", action_repeat=2),
        DCSTask("reacher", "easy", action_repeat=4, ground_plane_alpha=0.0),
        DCSTask("walker", "walk", action_repeat=2, ground_plane_alpha=1.0),
    )
}

#: Ground-plane alpha per domain (DCS ``ground_plane_alpha``); any other domain uses 0.3.
GROUND_PLANE_ALPHA: dict[str, float] = {t.domain: t.ground_plane_alpha for t in TASKS.values()}
DEFAULT_GROUND_PLANE_ALPHA = 0.3

#: Domains whose camera may move below the horizon (DCS ``limit_to_upper_quadrant`` is False only for reacher).
UNLIMITED_QUADRANT_DOMAINS = frozenset({"reacher"})

#: Rendered camera per domain where the suite does not render camera 0 (its ``load``: quadruped renders camera 2).
DOMAIN_CAMERA_IDS: dict[str, int] = {"quadruped": 2}

#: Physics control steps in one episode (every DCS task runs 1000 control steps).
EPISODE_PHYSICS_STEPS = 1000


def ground_plane_alpha(domain: str) -> float:
    """Ground-plane alpha the background distraction gives ``domain``'s ``grid`` material."""
    return GROUND_PLANE_ALPHA.get(domain, DEFAULT_GROUND_PLANE_ALPHA)


def default_action_repeat(domain: str, task: str) -> int:
    """The paper's action repeat for a DCS task, or 1 for any other dm_control task."""
    entry = TASKS.get(f"{domain}-{task}")
    return entry.action_repeat if entry else 1


def default_camera_id(domain: str, task: str) -> int:
    """The camera the suite renders for a task: the task table's, else the domain's (quadruped 2), else 0."""
    entry = TASKS.get(f"{domain}-{task}")
    return entry.camera_id if entry else DOMAIN_CAMERA_IDS.get(domain, 0)
