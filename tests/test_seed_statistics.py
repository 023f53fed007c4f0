"""The one mean ± standard error formula of every table and curve (sb3_core.zoo.seed_statistics)."""

import math

import numpy as np
import pytest

from sb3_core.zoo.seed_statistics import mean_stderr, mean_stderr_floats, sample_std, stderr_from_std


def test_standard_error_is_the_sample_deviation_over_root_n():
    mean, stderr = mean_stderr_floats([1.0, 2.0, 6.0])
    assert mean == pytest.approx(3.0)
    # Sample variance ((2^2 + 1^2 + 3^2) / 2 = 7), hand-computed: sqrt(7 / 3).
    assert stderr == pytest.approx(math.sqrt(7.0 / 3.0), rel=1e-12)


def test_one_value_has_no_standard_error_and_none_has_no_mean():
    mean, stderr = mean_stderr_floats([4.5])
    assert mean == 4.5 and math.isnan(stderr)
    assert all(math.isnan(v) for v in mean_stderr_floats([]))


def test_along_an_axis_each_column_is_its_own_sample():
    runs = np.array([[0.0, 10.0], [2.0, 10.0], [4.0, 13.0]])  # three seeds, two evaluation steps
    mean, stderr = mean_stderr(runs, axis=0)
    np.testing.assert_allclose(mean, [2.0, 11.0])
    np.testing.assert_allclose(stderr, [2.0 / math.sqrt(3.0), 1.0])
    mean, stderr = mean_stderr(runs[:1], axis=0)
    np.testing.assert_allclose(mean, [0.0, 10.0])
    assert np.isnan(stderr).all()


def test_a_stored_deviation_gives_the_same_standard_error_and_one_value_stores_no_spread():
    values = [1.0, 2.0, 6.0]
    assert stderr_from_std(sample_std(values), len(values)) == pytest.approx(mean_stderr_floats(values)[1], rel=1e-12)
    assert sample_std([4.5]) == 0.0
