"""The action check every environment family runs before its simulator sees an action.

The rule is Gymnasium's ``ClipAction`` convention: a finite action outside the action space is clipped to its bounds
(as a policy's squashed or noisy output often is), while NaN, inf and a wrong shape are refused. dm_control turns a
NaN action into a ``PhysicsError`` several steps deep (after an absl warning), robosuite steps it silently, and a
wrong shape fails inside either with a long traceback. Checking here, before anything is written to the simulation,
gives one clear error and leaves the environment usable; clipping here gives both families the same action.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def _describe(array: np.ndarray) -> str:
    return np.array2string(array, threshold=20, precision=4, separator=", ")


def accepted_actions(space: spaces.Box) -> str:
    """The rule, in the words every action error ends with."""
    return f"accepted: finite values of shape {space.shape}, clipped to the action space {space}"


def check_action(action: Any, space: spaces.Box) -> np.ndarray:
    """Return ``action`` as a float64 array clipped to the space's bounds; raise for NaN, inf or a wrong shape.

    :param action: the action passed to ``step``.
    :param space: the environment's ``action_space``.
    :return: the action as a new float64 array, within ``[space.low, space.high]``.
    :raises ValueError: naming the action (or that none was given), what was wrong with it and the accepted actions.
    """
    accepted = accepted_actions(space)
    if action is None:  # np.array(None, dtype=float) is nan of shape (): say what is missing instead
        raise ValueError(f"step() needs an action; got None; {accepted}.")
    try:
        array = np.array(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"Action {action!r} is not an array of numbers; {accepted}.") from None
    if array.shape != space.shape:
        raise ValueError(f"Action {_describe(array)} has shape {array.shape}; {accepted}.")
    bad = ~np.isfinite(array)
    if bad.any():
        where = np.flatnonzero(bad).tolist()
        raise ValueError(
            f"Action {_describe(array)} contains NaN or inf (at flat index {', '.join(map(str, where))}); {accepted}."
        )
    # Clip, as Gymnasium's ClipAction does: out-of-range values become the nearest bound.
    return np.clip(array, space.low, space.high)
