"""The action check every environment family runs before its simulator sees an action.

dm_control turns a NaN action into a ``PhysicsError`` several steps deep (after an absl warning), robosuite steps it
silently, and a wrong shape fails inside either with a long traceback. Checking here, before anything is written to
the simulation, gives one clear error and leaves the environment usable.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def _describe(array: np.ndarray) -> str:
    return np.array2string(array, threshold=20, precision=4, separator=", ")


def check_action(action: Any, space: spaces.Box) -> np.ndarray:
    """Return ``action`` as a float64 array if it has the space's shape and only finite values; else raise.

    :param action: the action passed to ``step``.
    :param space: the environment's ``action_space``.
    :return: the action as a new float64 array.
    :raises ValueError: naming the action, what was wrong with it and the accepted action space.
    """
    accepted = f"accepted: finite values within the action space {space}"
    try:
        array = np.array(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"Action {action!r} is not an array of numbers; {accepted}.") from None
    if array.shape != space.shape:
        raise ValueError(
            f"Action {_describe(array)} has shape {array.shape}, expected shape {space.shape} for the action "
            f"space {space}."
        )
    bad = ~np.isfinite(array)
    if bad.any():
        where = np.flatnonzero(bad).tolist()
        raise ValueError(
            f"Action {_describe(array)} contains NaN or inf (at flat index {', '.join(map(str, where))}); {accepted}."
        )
    return array
