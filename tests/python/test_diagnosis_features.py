"""Curve features of the gap diagnosis (rockfill.diagnosis.data.features, docs/diagnosis.md): the
yield of a compression curve, where its stiffness falls."""
import math

import numpy as np
import pytest

from rockfill.diagnosis.data import features


STEPS_KPA = np.arange(100.0, 1001.0, 100.0)  # the loading branch of DU50.1/DU50.2


def test_a_curve_that_does_not_lose_stiffness_has_no_yield():
    """A linear elastic curve (eps = sigma / M) and a stiffening one (Hertz-like, eps ~ sigma^(2/3))
    never lose stiffness: bend ratio 1, yield not reached (the branch's top stress). In d eps / d
    log10 sigma the linear curve's slope grows tenfold from 100 kPa to 1 MPa, and the former
    definition put its 'yield' near 550 kPa with a bend ratio of 6.6."""
    for eps in (STEPS_KPA / 50e3, 1e-3 * (STEPS_KPA / 1e3) ** (2 / 3)):
        assert features.compliance_bend(STEPS_KPA, eps) == (1000.0, 1.0)
    f = features.curve_features(np.arange(1, 11), ["loading"] * 10, STEPS_KPA, np.full(10, 24.0), STEPS_KPA / 50e3)
    assert f["yield_stress_kPa"] == 1000.0 and f["bend_ratio"] == 1.0


@pytest.mark.parametrize("sigma_y", [300.0, 500.0, 700.0])
def test_the_yield_of_an_elastic_then_clastic_curve_is_found_where_the_stiffness_falls(sigma_y):
    """Hertz-like stiffening below sigma_y, then a normal compression line of Cc = 10 times the
    elastic compressibility per log cycle at the yield (the shape of a clastic yield): the yield is
    within one load step of sigma_y and the bend ratio is the compliance's jump there."""
    s = STEPS_KPA
    elastic = 1e-3 * (s / 1e3) ** (2 / 3)
    slope_at_yield = (2 / 3) * 1e-3 * (sigma_y / 1e3) ** (2 / 3) * math.log(10)  # d eps / d log10 sigma
    eps = np.where(s <= sigma_y, elastic, 1e-3 * (sigma_y / 1e3) ** (2 / 3)
                   + 10 * slope_at_yield * np.log10(np.maximum(s, sigma_y) / sigma_y))
    y, ratio = features.compliance_bend(s, eps)
    assert abs(y - sigma_y) <= 100.0 and ratio > 3
    # a softer start (bedding: the first step twice as compliant) does not hide the yield
    bedded = eps + np.where(s > 100, 0.5 * (eps[1] - eps[0]), 0.0)
    assert abs(features.compliance_bend(s, bedded)[0] - sigma_y) <= 100.0
