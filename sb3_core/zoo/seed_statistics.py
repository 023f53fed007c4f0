"""Mean and standard error across independent runs (seeds) or episodes: the one formula every table uses.

The standard error is the sample standard deviation (``ddof=1``) over ``sqrt(n)``. With a single value it is
undefined: ``nan`` (a table shows it as missing, a curve draws no band), never 0, which would claim certainty.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np


@overload
def mean_stderr(values: Sequence[float] | np.ndarray, axis: None = None) -> tuple[float, float]: ...
@overload
def mean_stderr(values: Sequence[float] | np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]: ...
def mean_stderr(
    values: Sequence[float] | np.ndarray, axis: int | None = None
) -> tuple[float | np.ndarray, float | np.ndarray]:
    """Mean and standard error of ``values`` along ``axis`` (``None``: all of them).

    :param values: one value per run (or per episode); with ``axis``, an array with runs along that axis.
    :param axis: the axis the runs lie on.
    :return: ``(mean, stderr)``, floats (``np.float64``) for ``axis=None``, else arrays without that axis (for
        one-dimensional ``values`` numpy scalars, which act as 0-d arrays); ``nan`` for the mean of nothing and for
        the standard error of fewer than two values.
    """
    array = np.asarray(values, dtype=float)
    n = array.size if axis is None else array.shape[axis]
    if n == 0:
        shape = () if axis is None else np.delete(np.array(array.shape), axis)
        return np.full(shape, math.nan)[()], np.full(shape, math.nan)[()]
    mean = array.mean(axis=axis)
    if n < 2:
        return mean, np.full_like(mean, math.nan)[()]
    return mean, stderr_from_std(array.std(axis=axis, ddof=1), n)


def stderr_from_std(std: float | np.ndarray, n: int | np.ndarray) -> float | np.ndarray:
    """The standard error of a mean of ``n`` values from their sample standard deviation (``ddof=1``): what a
    summary that stores the deviation and the count (a ``results.csv`` row) gives back."""
    return std / np.sqrt(n)


def sample_std(values: Sequence[float] | np.ndarray) -> float:
    """The sample standard deviation (``ddof=1``) of a flat sequence, as the results files store it per evaluation;
    0.0 for a single value (a number every reader accepts; the count says it is no measured spread)."""
    array = np.asarray(values, dtype=float)
    return float(array.std(ddof=1)) if array.size > 1 else 0.0


def mean_stderr_floats(values: Sequence[float]) -> tuple[float, float]:
    """:func:`mean_stderr` of a flat sequence as two Python floats (for CSV rows and records)."""
    mean, stderr = mean_stderr(values)
    return float(mean), float(stderr)
