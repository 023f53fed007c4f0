"""Errors the algorithms raise while training."""

from __future__ import annotations


class TrainingDivergedError(FloatingPointError):
    """A loss or training metric became NaN or infinite; the message names it and the update or step."""
