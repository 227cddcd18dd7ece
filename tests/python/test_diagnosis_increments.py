"""Readings and increments of a curve (rockfill.diagnosis.data.increments, docs/diagnosis-statistics.md)."""
import numpy as np


def test_increments_round_trip_within_each_test():
    from rockfill.diagnosis.data.increments import to_cumulative, to_increments
    blocks = [slice(0, 3), slice(3, 5)]
    Y = np.array([[1.0, 3.0, 6.0, 10.0, 15.0]])
    Z = to_increments(Y, blocks)
    np.testing.assert_array_equal(Z, [[1.0, 2.0, 3.0, 10.0, 5.0]])
    np.testing.assert_array_equal(to_cumulative(Z, blocks), Y)
