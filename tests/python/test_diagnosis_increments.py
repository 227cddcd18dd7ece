"""Readings and increments of a curve (rockfill.diagnosis.data.increments, docs/diagnosis-statistics.md)."""
import numpy as np
import pytest


def test_increments_round_trip_within_each_test():
    from rockfill.diagnosis.data.increments import to_cumulative, to_increments
    blocks = [slice(0, 3), slice(3, 5)]
    Y = np.array([[1.0, 3.0, 6.0, 10.0, 15.0]])
    Z = to_increments(Y, blocks)
    np.testing.assert_array_equal(Z, [[1.0, 2.0, 3.0, 10.0, 5.0]])
    np.testing.assert_array_equal(to_cumulative(Z, blocks), Y)


PHASES = ["seating", "loading", "wetting", "hold", "hold", "unloading", "seating", "loading"]
BLOCKS = [slice(0, 6), slice(6, 8)]


def test_wetting_and_its_holds_are_measured_from_the_reading_before_the_wetting():
    from rockfill.diagnosis.data.increments import Coordinates
    c = Coordinates.anchored(BLOCKS, PHASES)
    assert c.ref == (-1, 0, 1, 1, 1, 4, -1, 6)
    Y = np.array([[0.0, 1.0, 3.0, 7.0, 8.0, 6.0, 0.0, 2.0]])
    np.testing.assert_array_equal(c.to_coordinates(Y), [[0.0, 1.0, 2.0, 6.0, 7.0, -2.0, 0.0, 2.0]])
    np.testing.assert_allclose(c.to_readings(c.to_coordinates(Y)), Y)
    assert Coordinates.increments(BLOCKS).is_increments() and not c.is_increments()


def test_a_collapse_whose_timing_varies_is_one_coordinate_step_at_every_reading_after_it():
    """A packing collapses by 5 in the wetting or in the first hold: the increments of the
    hold differ between the two (0 or 5), the anchored coordinates after the collapse do not."""
    from rockfill.diagnosis.data.increments import Coordinates, to_increments
    early = [0.0, 1.0, 6.0, 6.0, 6.0, 5.0, 0.0, 1.0]
    late = [0.0, 1.0, 1.0, 6.0, 6.0, 5.0, 0.0, 1.0]
    Y = np.array([early, late])
    Z = Coordinates.anchored(BLOCKS, PHASES).to_coordinates(Y)
    assert np.ptp(Z[:, 3:6], axis=0).max() == 0.0
    assert np.ptp(to_increments(Y, BLOCKS)[:, 3], axis=0) == 5.0


def test_readings_variance_is_the_diagonal_of_m_diag_v_m_transpose_and_matches_sampling():
    from rockfill.diagnosis.data.increments import Coordinates
    c = Coordinates.anchored(BLOCKS, PHASES)
    v = np.arange(1.0, 9.0)
    M = c.inverse()
    np.testing.assert_allclose(c.readings_variance(v), np.diag((M * v) @ M.T))
    # y4 = z0 + z1 + z4 (the hold measured from reading 1); y5 = y4 + z5
    np.testing.assert_allclose(c.readings_variance(v)[[4, 5]], [1 + 2 + 5, 1 + 2 + 5 + 6])
    Z = np.random.default_rng(5).normal(size=(200000, 8)) * np.sqrt(v)
    np.testing.assert_allclose(c.to_readings(Z).var(0), c.readings_variance(v), rtol=0.02)
    np.testing.assert_allclose(Coordinates.increments(BLOCKS).readings_variance(v)[:6], np.cumsum(v[:6]))


def test_a_part_that_cuts_a_reference_is_refused():
    from rockfill.diagnosis.data.increments import Coordinates
    c = Coordinates.anchored(BLOCKS, PHASES)
    assert c.part(slice(6, 8)).ref == (-1, 0)
    with pytest.raises(ValueError, match="refer to readings before them"):
        c.part(slice(2, 6))
