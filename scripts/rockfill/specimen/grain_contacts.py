"""Contacts between grains, engine-neutral: what the preparation's jamming test (contacts per grain)
and packing.csv (rockfill.protocol.packing_state) are computed from. Our engine's scene gives
them through of_scene; the stock-YADE reference builds the same record from its interactions
(rockfill.engines.yade_oedometer)."""
from typing import NamedTuple, Optional

import numpy as np

LEFT, RIGHT, BOTTOM, TOP = range(4)


class GrainContacts(NamedTuple):
    """The touching contacts of a packing by grain. grain_a, grain_b: the grains of the two disks
    of each touching disk-disk contact (a disk outside any grain counts as a grain of its own);
    fn (compression +), fs: its normal and shear force; fx, fy: its force on the second disk;
    wall_grain: the grain of the disk of each touching wall contact; n_grains; centroid: the
    grains' mass centroids (n_grains x 2) and area: the box's area, both None where only the
    counts are wanted."""
    grain_a: np.ndarray
    grain_b: np.ndarray
    fn: np.ndarray
    fs: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    wall_grain: np.ndarray
    n_grains: int
    centroid: Optional[np.ndarray] = None
    area: Optional[float] = None


def grain_keys(S):
    """A grain id per body of a scene; a body outside any grain (id -1) is a grain of its own."""
    grain = S.bodyGrains()
    alone = grain < 0
    key = grain.copy()
    key[alone] = (grain.max() + 1 if grain.size else 0) + np.arange(int(alone.sum()))
    return key


def grain_centroids(S, key):
    """Mass centroid of each grain (rows indexed by the bodies' `key`, from grain_keys)."""
    pos, mass = S.bodyPositions(), S.bodyMasses()
    total = np.maximum(np.bincount(key, mass), 1e-300)
    return np.column_stack([np.bincount(key, mass * pos[:, 0]) / total, np.bincount(key, mass * pos[:, 1]) / total])


def of_scene(S, walls=None) -> GrainContacts:
    """The grain contacts of our engine's scene; with the wall ids (left, right, bottom, top) also
    the centroids and the box area, for the pressure between grains."""
    key = grain_keys(S)
    g = key[S.diskBodies()]
    c = S.contacts()
    centroid = area = None
    if walls is not None:
        centroid = grain_centroids(S, key)
        x0, x1 = S.wallPoint(walls[LEFT])[0], S.wallPoint(walls[RIGHT])[0]
        y0, y1 = S.wallPoint(walls[BOTTOM])[1], S.wallPoint(walls[TOP])[1]
        area = (x1 - x0) * (y1 - y0)
    return GrainContacts(g[c["a"]], g[c["b"]], c["fn"], c["fs"], c["fx"], c["fy"],
                         g[S.wallContacts()["disk"].astype(int)], int(key.max()) + 1 if key.size else 0, centroid, area)


def coordination(gc: GrainContacts) -> float:
    """Mean number of disk contacts a grain has with other grains and walls (the constraints
    that jam it)."""
    return (2.0 * float(np.sum(gc.grain_a != gc.grain_b)) + len(gc.wall_grain)) / max(gc.n_grains, 1)


def pressure(gc: GrainContacts) -> float:
    """Mean stress carried between grains (Love-Weber), compression positive:
    p = sum(f . l) / (2 A) over touching contacts between disks of different grains, f the force
    on the second disk, l the branch vector between the two grains' centroids (a bonded grain
    is nearly rigid), A the box area; walls excluded. Forces inside a grain (its contacts and
    bonds) are left out: in equilibrium their sum is zero (a self-stressed body carries no
    mean stress), and while the clumps of a grain vibrate they only add noise (measured at scale
    0.3: a 'pressure' of 5 kPa from grains with one contact each)."""
    between = gc.grain_a != gc.grain_b
    if not np.any(between):
        return 0.0
    branch = gc.centroid[gc.grain_b[between]] - gc.centroid[gc.grain_a[between]]
    total = float(np.sum(gc.fx[between] * branch[:, 0] + gc.fy[between] * branch[:, 1]))
    return total / (2.0 * abs(gc.area))
