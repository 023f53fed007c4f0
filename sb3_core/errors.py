"""Errors the algorithms raise for their options and while training."""

from __future__ import annotations


class OptionError(ValueError):
    """An option's value is refused (:meth:`sb3_core.CoReSAC.check_options`): not accepted, or it would do nothing.

    :param option: the option's name (a tool that reads options from several sources names the one it came from).
    :param message: one line naming the option, what was given and what is accepted.
    """

    def __init__(self, option: str, message: str):
        super().__init__(message)
        self.option = option


class TrainingDivergedError(FloatingPointError):
    """A loss or training metric became NaN or infinite; the message names it and the update or step."""
