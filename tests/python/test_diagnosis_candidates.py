"""Candidate effects and calibration parameters of the gap diagnosis
(rockfill.diagnosis.model.candidates, docs/diagnosis.md): bad specifications are named, and E1's
strength is the decades of flooded bond strength lost."""
import math

import numpy as np
import pytest

from rockfill.diagnosis.model import candidates, designs
from rockfill.inputs.params import InputFileError


@pytest.mark.parametrize("spec, match", [
    ("weakening=0.5", r"unknown candidate 'weakening'"),
    ("weakeningSuction=1e6", r"weakeningSuction shapes an effect but does not switch it on"),
    ("weakeningLoss=0.2:0.5", r"the range must start at 0"),
    ("weakeningLoss=abc", r"'abc' is not a number"),
    ("sideWallFriction=-1", r"the upper end must be > 0"),
    ("weibullModulus=0", r"give the smallest modulus"),
    ("weakeningLoss=1", r"outside the engine's range: E1 weakeningLoss = 1: allowed range is \[0, 1\)"),
])
def test_bad_candidates_are_named(spec, match):
    with pytest.raises(InputFileError, match=match):
        candidates.parse_candidate(spec)


def test_e1_strength_is_the_decades_of_flooded_bond_strength_lost():
    """s = -log10(1 - a): the flooded strength log10(sigma_c (1 - a)) = log10 sigma_c - s is linear in
    the unit inputs (bond strength on a log scale), and the engine gets back the value a."""
    c = candidates.parse_candidate("weakeningLoss=0.95")
    assert c.hi == pytest.approx(-math.log10(0.05))
    for a in (0.0, 0.3, 0.8, 0.95):
        assert c.engine_value(c.strength_of(a)) == pytest.approx(a, abs=1e-12)
    calib = candidates.parse_calibration("test.bond_strength=2e6:3e7:log")
    space = designs.Space([calib], [c])
    for ub, us in ((0.2, 0.1), (0.7, 0.5), (0.9, 0.95)):
        _, effects = space.request_inputs(np.array([ub]), {"weakeningLoss": us})
        wet = calib.from_unit(ub) * (1 - dict(effects)["weakeningLoss"])
        assert math.log10(wet) == pytest.approx(math.log10(calib.from_unit(ub)) - us * c.hi, abs=1e-12)
    # a uniform design puts 69 % of its runs above a = 0.6 (37 % if it were uniform in a)
    assert 1 - c.strength_of(0.6) / c.hi == pytest.approx(0.694, abs=1e-3)
    assert c.describe_strength(c.strength_of(0.8)) == "weakeningLoss = 0.8"
    assert "strength -log10(1 - a) in [0, 1.3]" in c.describe_range()
    e2 = candidates.parse_candidate("corrosionRate=0.01")  # the others: strength = value
    assert e2.hi == 0.01 and e2.engine_value(0.004) == 0.004
