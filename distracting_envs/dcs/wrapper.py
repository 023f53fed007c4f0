"""The dm_env wrapper every distraction shares: re-sample at reset (and at an auto-reset), advance at every step."""

from __future__ import annotations

import abc
from typing import Any

import dm_env
import numpy as np


class Distraction(abc.ABC):
    """What a distraction does to a dm_control ``Physics``; :class:`DistractionWrapper` decides when.

    Subclasses keep their own state and draw all randomness from the ``random`` argument of :meth:`reset` and the
    ``random`` attribute, so a single seeded ``RandomState`` per distraction makes them reproducible.
    """

    #: Name used in ``info`` keys and errors.
    name = "distraction"

    def __init__(self) -> None:
        self.random = np.random.RandomState()

    @abc.abstractmethod
    def reset(self, physics: Any) -> None:
        """Draw a new distraction for an episode that just started and apply it."""

    @abc.abstractmethod
    def step(self, physics: Any) -> None:
        """Advance the distraction by one control step (a no-op for static ones) and apply it."""

    def state(self) -> dict[str, Any]:
        """The current distraction, for ``info`` (copies, safe to keep)."""
        return {}


class DistractionWrapper(dm_env.Environment):
    """Applies a :class:`Distraction` to the wrapped dm_env environment, as the suite's wrappers do.

    The distraction is re-sampled after every reset and whenever a step returns ``first()`` (an auto-reset), and
    advanced after every other step, i.e. once per physics control step. Unknown attributes (``physics``, ``task``,
    other wrappers' attributes) are forwarded to the wrapped environment, so wrappers compose.

    :param env: the dm_env environment to wrap (a dm_control ``Environment`` or another wrapper).
    :param distraction: what to apply.
    """

    def __init__(self, env: dm_env.Environment, distraction: Distraction) -> None:
        self._env = env
        self.distraction = distraction

    def reset(self) -> dm_env.TimeStep:
        time_step = self._env.reset()
        self.distraction.reset(self._env.physics)
        return time_step

    def step(self, action: Any) -> dm_env.TimeStep:
        time_step = self._env.step(action)
        if time_step.first():
            self.distraction.reset(self._env.physics)
        else:
            self.distraction.step(self._env.physics)
        return time_step

    def observation_spec(self) -> Any:
        return self._env.observation_spec()

    def action_spec(self) -> Any:
        return self._env.action_spec()

    def reward_spec(self) -> Any:
        return self._env.reward_spec()

    def discount_spec(self) -> Any:
        return self._env.discount_spec()

    def close(self) -> None:
        self._env.close()

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # private names are never forwarded (and this keeps unpickling safe)
            raise AttributeError(name)
        return getattr(self._env, name)
