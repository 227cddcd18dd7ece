"""The specimen's generation steps that could fail for some seeds, over many seeds: the placement
of the exo-disks for the radius expansion and their replacement by hexagonal grains."""
import math

import numpy as np
import pytest

from rockfill.inputs import params
from rockfill.specimen import builder


def _placed(p, scale, seed):
    rng = np.random.default_rng(seed)
    g = p["grains"]
    w, h = p["box"]["width"] * math.sqrt(scale), p["box"]["height"] * math.sqrt(scale)
    n = max(1, int(round(g["count"] * scale)))
    R = builder.exo_radii(p, n, rng)
    xy, alpha = builder.place_exo_disks(R, w, h, rng, g["undersize"])
    return R, xy, alpha, w, h


@pytest.mark.parametrize("scale", [0.03, 0.1, 1.0])
def test_exo_disks_are_placed_without_overlap_for_every_seed(scale):
    """Seed 599 at scale 0.03 used to stop with 'could not place exo-disk 9 of 10' (random
    sequential placement at a fixed size); the cell placement cannot fail."""
    p = params.load_study()
    seeds = range(200) if scale < 1 else range(5)
    for seed in seeds:
        R, xy, alpha, w, h = _placed(p, scale, seed)
        r = alpha * R
        assert 0 < alpha <= p["grains"]["undersize"]
        assert np.all(xy[:, 0] - r >= 0) and np.all(xy[:, 0] + r <= w + 1e-12), seed
        assert np.all(xy[:, 1] - r >= 0) and np.all(xy[:, 1] + r <= h + 1e-12), seed
        d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
        gap = d - (r[:, None] + r[None, :])
        np.fill_diagonal(gap, np.inf)
        assert gap.min() > 0, (seed, gap.min())


def test_placement_is_deterministic_and_random_per_seed():
    p = params.load_study()
    a = _placed(p, 0.1, 7)[1]
    assert np.array_equal(a, _placed(p, 0.1, 7)[1])
    assert not np.allclose(a, _placed(p, 0.1, 8)[1])


def test_seed_599_at_scale_003_builds_its_grains():
    """The seed that failed: placement, then the hexagonal grains inside the exo-disks, each of 19
    sub-disks of radius 0.2 R that stay inside their exo-disk (the replacement creates no
    overlap)."""
    p = params.load_study()
    R, xy, alpha, w, h = _placed(p, 0.03, 599)
    spec = builder.hex_grains(p, xy, R, np.random.default_rng(0), w, h)
    a = spec.a
    assert np.all(np.bincount(a["clump_grain"][a["disk_clump"]]) == 19)
    centre = xy[a["clump_grain"][a["disk_clump"]]]
    reach = np.hypot(a["disk_x"] - centre[:, 0], a["disk_y"] - centre[:, 1]) + a["disk_r"]
    assert np.all(reach <= R[a["clump_grain"][a["disk_clump"]]] * (1 + 1e-9))
    np.testing.assert_allclose(spec.envelope_area(), np.sum(np.pi * R ** 2))
    # the sub-disks fill 19 x 0.04 = 0.76 of their envelopes (the study's density reading)
    assert spec.solid_area() / spec.envelope_area() == pytest.approx(0.76, rel=1e-12)
