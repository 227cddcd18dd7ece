"""Case builders for the engine-neutral ``rockfill-case/1`` format (docs/case-format.md).

Pure numpy: no engine code, no yade.

Every builder returns a plain, JSON-serialisable dict (lists of Python floats/ints), fully
determined by its arguments (``seed`` included).
"""

import json
import math
import os

import numpy as np

from rockfill.common.atomic import atomic_write_text
from rockfill.common.stiffness import series
from rockfill.inputs.params import read_json

FORMAT = "rockfill-case/1"

__all__ = [
    "FORMAT",
    "series",
    "two_disk_collision",
    "confined_compression",
    "clumped_specimen",
    "bonded_pair_tension",
    "validate_case",
    "save_case",
    "load_case",
]


# ----------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------

def _flist(a):
    return [float(v) for v in np.asarray(a, dtype=float).ravel()]


def _ilist(a):
    return [int(v) for v in np.asarray(a).ravel()]


def _box_walls(width, height, kn, ks, mu, top_velocity=(0.0, 0.0)):
    """Walls of the box [0,width]x[0,height]: left, right, bottom, top (normals +x,-x,+y,-y)."""
    def wall(point, normal, vel=(0.0, 0.0)):
        return {"point": [float(point[0]), float(point[1])],
                "normal": [float(normal[0]), float(normal[1])],
                "kn": float(kn), "ks": float(ks), "mu": float(mu),
                "velocity": [float(vel[0]), float(vel[1])]}
    return [
        wall((0.0, 0.0), (1.0, 0.0)),
        wall((width, 0.0), (-1.0, 0.0)),
        wall((0.0, 0.0), (0.0, 1.0)),
        wall((0.0, height), (0.0, -1.0), top_velocity),
    ]


def _make_case(x, y, r, clump, material, walls, dt, damping, gravity, steps, record_every,
               track, vx=None, vy=None, omega=None, fixed=None, bonds=None):
    n = len(r)
    z = [0.0] * n
    case = {
        "format": FORMAT,
        "disks": {
            "x": _flist(x), "y": _flist(y), "r": _flist(r), "clump": _ilist(clump),
            "vx": _flist(vx) if vx is not None else list(z),
            "vy": _flist(vy) if vy is not None else list(z),
            "omega": _flist(omega) if omega is not None else list(z),
        },
        "material": {k: float(v) for k, v in material.items()},
        "walls": walls,
        "dt": float(dt),
        "damping": float(damping),
        "gravity": [float(gravity[0]), float(gravity[1])],
        "steps": int(steps),
        "record_every": int(record_every),
        "track": [int(t) for t in track],
    }
    if fixed is not None:
        case["disks"]["fixed"] = [bool(f) for f in fixed]
    if bonds is not None:
        case["bonds"] = bonds
    validate_case(case)
    return case


class _CellGrid:
    """Uniform cell grid over points, for O(N) neighbour queries (cell >= search radius)."""

    def __init__(self, x, y, cell):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self.cell = float(cell)
        self.x0 = float(x.min()) - 1e-12 if len(x) else 0.0
        self.y0 = float(y.min()) - 1e-12 if len(y) else 0.0
        cx = np.floor((x - self.x0) / self.cell).astype(np.int64)
        cy = np.floor((y - self.y0) / self.cell).astype(np.int64)
        self.nx = int(cx.max()) + 1 if len(x) else 1
        self.ny = int(cy.max()) + 1 if len(y) else 1
        cid = cx * self.ny + cy
        order = np.argsort(cid, kind="stable")
        counts = np.bincount(cid, minlength=self.nx * self.ny)
        cap = int(counts.max()) if len(x) else 1
        table = np.full((self.nx * self.ny, cap), -1, dtype=np.int64)
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        sorted_cid = cid[order]
        slot = np.arange(len(x)) - starts[sorted_cid]
        table[sorted_cid, slot] = order
        self.table = table
        self.cx = cx
        self.cy = cy

    def candidate_pairs(self):
        """All pairs (i<j) of points in the same or adjacent cells."""
        n = len(self.cx)
        if n < 2:
            e = np.zeros(0, dtype=np.int64)
            return e, e
        I, J = [], []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                ncx = self.cx + dx
                ncy = self.cy + dy
                ok = (ncx >= 0) & (ncx < self.nx) & (ncy >= 0) & (ncy < self.ny)
                idx = np.nonzero(ok)[0]
                cand = self.table[ncx[idx] * self.ny + ncy[idx]]          # (k, cap)
                ii = np.repeat(idx, cand.shape[1])
                jj = cand.ravel()
                keep = jj > ii
                I.append(ii[keep])
                J.append(jj[keep])
        return np.concatenate(I), np.concatenate(J)


def _overlapping_pairs(x, y, r, tol=0.0):
    """Pairs (i<j) of disks with centre distance < r_i + r_j + tol, plus that distance."""
    rmax = float(np.max(r))
    grid = _CellGrid(x, y, 2.0 * rmax + max(tol, 0.0))
    i, j = grid.candidate_pairs()
    dx = x[j] - x[i]
    dy = y[j] - y[i]
    d = np.hypot(dx, dy)
    hit = d < r[i] + r[j] + tol
    return i[hit], j[hit], d[hit], dx[hit], dy[hit]


def _relax_no_overlap(x, y, r, width, height, max_iter=20000, gap=1e-3):
    """Push overlapping disks apart (pure geometry) until no pair is closer than ``gap``
    (relative to the smallest radius) and all disks lie inside the box. Each overlapping pair
    is pushed apart to 10 gaps (an overshoot that speeds up convergence)."""
    x = x.copy()
    y = y.copy()
    clear = gap * float(np.min(r))
    for it in range(max_iter):
        np.clip(x, r + clear, width - r - clear, out=x)
        np.clip(y, r + clear, height - r - clear, out=y)
        i, j, d, dx, dy = _overlapping_pairs(x, y, r, tol=clear)
        if len(i) == 0:
            return x, y, it
        d = np.maximum(d, 1e-12 * float(np.min(r)))
        push = 0.5 * (r[i] + r[j] + 10.0 * clear - d) / d
        mx = np.zeros_like(x)
        my = np.zeros_like(y)
        np.add.at(mx, i, -push * dx)
        np.add.at(my, i, -push * dy)
        np.add.at(mx, j, push * dx)
        np.add.at(my, j, push * dy)
        x += mx
        y += my
    raise ValueError("placement: could not remove overlaps after %d iterations "
                     "(packing fraction too high?)" % max_iter)


# ----------------------------------------------------------------------------------------
# builders
# ----------------------------------------------------------------------------------------

def two_disk_collision(r=0.01, density=2052.0, kn=5e8, v=0.5, steps=None, dt=None,
                       gap=0.02, record_every=1):
    """Two equal free disks approaching head-on along x; each moves at speed ``v`` towards
    the other (approach speed 2v). ``gap`` is the initial surface gap relative to ``r``.

    No walls, no damping, no gravity, ks = 0, mu = 0; both disks tracked, every step recorded.
    dt defaults to 0.02*pi*sqrt(m*/k) (50 steps per contact), with m* = m/2 and
    k = kn/2 the contact (series) stiffness; steps defaults to approach + contact + as long
    again after separation.
    """
    r = float(r)
    m = density * math.pi * r * r
    m_eff = 0.5 * m
    k_contact = series(kn, kn)
    t_contact = math.pi * math.sqrt(m_eff / k_contact)
    if dt is None:
        dt = 0.02 * t_contact
    g = gap * r
    if steps is None:
        t_approach = g / (2.0 * v)
        steps = int(math.ceil((2.0 * t_approach + t_contact) / dt)) + 20
    x = [-(r + 0.5 * g), r + 0.5 * g]
    material = {"density": density, "kn": kn, "ks": 0.0, "mu": 0.0}
    return _make_case(x, [0.0, 0.0], [r, r], [-1, -1], material, [], dt, 0.0, (0.0, 0.0),
                      steps, record_every, [0, 1], vx=[v, -v])


def confined_compression(n=200, seed=0, rmin=0.005, ratio=1.5, packing=0.78, density=2052.0,
                         kn=5e8, ks=5e8, mu=0.5, wall_kn=5e8, wall_ks=5e8, wall_mu=0.0,
                         strain=0.03, steps=50000, record_every=500, damping=0.7):
    """About ``n`` free disks (radii uniform in [rmin, ratio*rmin]) in a square box of four
    walls (left, right, bottom, top), the top wall moving down at constant speed.

    The disks are placed at random and pushed apart geometrically until none overlap, at the
    area fraction ``packing`` (so contacts form early). The top wall travels ``strain`` times
    the box height over ``steps`` steps. dt = 0.2*sqrt(m_min/kn).
    """
    rng = np.random.default_rng(seed)
    r = rng.uniform(rmin, ratio * rmin, size=int(n))
    side = math.sqrt(float(np.sum(np.pi * r * r)) / packing)
    x = rng.uniform(r, side - r)
    y = rng.uniform(r, side - r)
    x, y, _ = _relax_no_overlap(x, y, r, side, side)
    m_min = density * math.pi * rmin * rmin
    dt = 0.2 * math.sqrt(m_min / kn)
    speed = strain * side / (steps * dt)
    walls = _box_walls(side, side, wall_kn, wall_ks, wall_mu, top_velocity=(0.0, -speed))
    material = {"density": density, "kn": kn, "ks": ks, "mu": mu}
    return _make_case(x, y, r, [-1] * len(r), material, walls, dt, damping, (0.0, 0.0),
                      steps, record_every, [0])


# Rhombus of four touching disks (hexagonal close packing), centres relative to the
# centroid, in units of the disk radius (mutual distance 2 between touching members).
_RHOMBUS = np.array([[-1.5, -0.5 * math.sqrt(3.0)],
                     [0.5, -0.5 * math.sqrt(3.0)],
                     [-0.5, 0.5 * math.sqrt(3.0)],
                     [1.5, 0.5 * math.sqrt(3.0)]])
_RHOMBUS_REACH = 1.0 + math.sqrt(3.0)       # bounding-circle radius of the clump / r


def _rhombus_members(sites, jit, theta, rad, idx):
    """Member centres (k, 4) x and y of the rhombus clumps at lattice sites idx."""
    c = np.cos(theta[idx])[:, None]
    s = np.sin(theta[idx])[:, None]
    lx = _RHOMBUS[None, :, 0] * rad[idx, None]
    ly = _RHOMBUS[None, :, 1] * rad[idx, None]
    mx = sites[idx, 0, None] + jit[idx, 0, None] + c * lx - s * ly
    my = sites[idx, 1, None] + jit[idx, 1, None] + s * lx + c * ly
    return mx, my


def _hex_sites(side, spacing, margin):
    """Hexagonal lattice points (rows along x) inside [margin, side-margin]^2."""
    dy = spacing * math.sqrt(3.0) / 2.0
    span = side - 2.0 * margin
    if span < 0:
        return np.zeros((0, 2))
    ny = int(math.floor(span / dy + 1e-9)) + 1
    pts = []
    for row in range(ny):
        off = 0.5 * spacing if row % 2 else 0.0
        nx = int(math.floor((span - off) / spacing + 1e-9)) + 1
        if nx <= 0:
            continue
        xs = margin + off + spacing * np.arange(nx)
        pts.append(np.column_stack((xs, np.full(nx, margin + row * dy))))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def _place_rhombi(rng, n, want, side, spacing, spread, jitter, rmax):
    """Rhombus clumps on a jittered hexagonal lattice of centroids with random orientations,
    redrawn until no two overlap. Returns (rmax, sites, radii, angles, jitter, good sites)."""
    if rmax is None:
        # the largest grain size whose lattice holds `want` sites
        est = side / (spacing * math.sqrt(0.5 * math.sqrt(3.0) * want))
        lo, hi = 0.3 * est, 1.5 * est
        for _ in range(50):
            mid = math.sqrt(lo * hi)
            cnt = len(_hex_sites(side, spacing * mid, (2.0 + jitter) * mid))
            if cnt >= want:
                lo = mid
            else:
                hi = mid
        rmax = lo
    rmax = float(rmax)
    rmin = rmax / (1.0 + spread)
    sites = _hex_sites(side, spacing * rmax, (2.0 + jitter) * rmax)
    if len(sites) < n:
        raise ValueError("clumped_specimen: box=%r holds only %d lattice sites for %d clumps "
                         "(rmax=%r)" % (side, len(sites), n, rmax))
    ns = len(sites)
    rad = rng.uniform(rmin, rmax, size=ns)
    theta = rng.uniform(0.0, 2.0 * math.pi, size=ns)
    jit = rng.uniform(-jitter, jitter, size=(ns, 2)) * rmax
    priority = rng.permutation(ns)

    # lattice neighbour pairs (distance ~ spacing): the only ones that can touch
    grid = _CellGrid(sites[:, 0], sites[:, 1], 1.05 * spacing * rmax)
    pi_, pj_ = grid.candidate_pairs()
    dd = np.hypot(sites[pj_, 0] - sites[pi_, 0], sites[pj_, 1] - sites[pi_, 1])
    near = dd < 1.01 * spacing * rmax
    pi_, pj_ = pi_[near], pj_[near]

    def members(idx):
        return _rhombus_members(sites, jit, theta, rad, idx)

    alive = np.ones(ns, dtype=bool)
    bad = np.ones(ns, dtype=bool)
    for _round in range(60):
        mx, my = members(np.arange(ns))
        rr = rad[:, None]
        out = ((mx - rr < 0) | (mx + rr > side) | (my - rr < 0) | (my + rr > side)).any(axis=1)
        a = alive[pi_] & alive[pj_]
        i, j = pi_[a], pj_[a]
        ddx = mx[j][:, None, :] - mx[i][:, :, None]
        ddy = my[j][:, None, :] - my[i][:, :, None]
        lim = (rad[i] + rad[j])[:, None, None]
        clash = ((ddx * ddx + ddy * ddy) < lim * lim).any(axis=(1, 2))
        bad = out & alive
        loser = np.where(priority[i[clash]] < priority[j[clash]], i[clash], j[clash])
        bad[loser] = True
        if not bad.any():
            break
        k = np.nonzero(bad)[0]
        theta[k] = rng.uniform(0.0, 2.0 * math.pi, size=len(k))
        jit[k] = rng.uniform(-jitter, jitter, size=(len(k), 2)) * rmax
    alive &= ~bad
    good = np.nonzero(alive)[0]
    return rmax, sites, rad, theta, jit, good


def clumped_specimen(n_clumps=1500, seed=0, box=0.5, scale=1.0, spread=0.2, spacing=4.6,
                     density=2052.0, kn=5e8, ks=5e8, mu=0.5, wall_kn=5e8, wall_ks=5e8,
                     wall_mu=0.5, damping=0.7, wall_speed=0.05, steps=10000,
                     record_every=100, gravity=(0.0, 0.0), rmax=None, v_init=0.0):
    """``round(n_clumps*scale)`` clumps of four equal touching disks (compact rhombus) in a
    square box of side ``box*sqrt(scale)`` with four walls, the top wall moving down at
    ``wall_speed``.

    ``scale`` keeps the grain size and grows the box with the count (benchmark variants);
    changing ``n_clumps`` alone keeps the box and changes the grain size. The member radius of
    each clump is uniform in [rmax/(1+spread), rmax]. Clumps sit on a hexagonal lattice of
    centroids (spacing ``spacing*rmax``, small jitter) with random orientations; orientations
    are redrawn until no two clumps overlap (O(N): only lattice neighbours can touch).
    Pass ``rmax`` to fix the grain size, otherwise it is chosen so the clumps fill the box.
    ``v_init`` > 0 gives every clump a random initial velocity of that magnitude (uniform
    direction, drawn after the placement, so the geometry does not depend on it): the
    placement leaves gaps, so without it no contact exists in the first steps.
    dt = 0.2*sqrt(m_min/kn) with m_min the smallest member disk's mass.
    """
    rng = np.random.default_rng(seed)
    n = int(round(n_clumps * scale))
    if n < 1:
        raise ValueError("clumped_specimen: n_clumps*scale must be >= 1, got %r" % (n,))
    side = float(box) * math.sqrt(scale)
    jitter = 0.3                       # lattice jitter amplitude / rmax
    if 2.0 * _RHOMBUS_REACH > math.sqrt(3.0) * spacing - 2.0 * math.sqrt(2.0) * jitter:
        raise ValueError("clumped_specimen: spacing=%r too small for the lattice-neighbour "
                         "overlap check" % (spacing,))
    fixed_rmax = rmax
    extra = 1.04
    for _attempt in range(6):
        want = int(math.ceil(n * extra)) + 2
        rmax, sites, rad, theta, jit, good = _place_rhombi(rng, n, want, side, spacing,
                                                           spread, jitter, fixed_rmax)
        if len(good) >= n or fixed_rmax is not None:
            break
        extra *= 1.02 * n / max(len(good), 1)
    if len(good) < n:
        raise ValueError("clumped_specimen: only %d of %d clumps placed (spacing=%r too "
                         "small?)" % (len(good), n, spacing))

    def members(idx):
        return _rhombus_members(sites, jit, theta, rad, idx)

    chosen = np.sort(rng.choice(good, size=n, replace=False))
    mx, my = members(chosen)
    x = mx.ravel()
    y = my.ravel()
    r = np.repeat(rad[chosen], 4)
    clump = np.repeat(np.arange(n), 4)
    m_min = density * math.pi * float(r.min()) ** 2
    dt = 0.2 * math.sqrt(m_min / kn)
    walls = _box_walls(side, side, wall_kn, wall_ks, wall_mu,
                       top_velocity=(0.0, -float(wall_speed)))
    material = {"density": density, "kn": kn, "ks": ks, "mu": mu}
    vx = vy = None
    if v_init:
        phi = rng.uniform(0.0, 2.0 * math.pi, size=n)
        vx = np.repeat(float(v_init) * np.cos(phi), 4)
        vy = np.repeat(float(v_init) * np.sin(phi), 4)
    return _make_case(x, y, r, clump, material, walls, dt, damping, gravity, steps,
                      record_every, [0], vx=vx, vy=vy)


def bonded_pair_tension(r=0.01, density=2052.0, bond_kn=1e8, bond_ks=None,
                        normal_strength=1000.0, shear_strength=None, pull_speed=0.01,
                        steps=None, dt=None, load_steps=1000, kn=5e8, ks=5e8, mu=0.5,
                        moment=False, record_every=1):
    """Two equal free disks touching (gap 0) on the x axis, joined by one bond, pulled apart.

    Disk 0 (at x = -r) is fixed at rest; disk 1 (at x = +r) is fixed too and moves in +x at
    the constant ``pull_speed`` (``fixed``: prescribed velocity, rotation blocked). The bond's
    normal force therefore grows linearly, ``F = bond_kn * pull_speed * t``, until it exceeds
    ``normal_strength`` at ``t_break = normal_strength / (bond_kn * pull_speed)``.

    ``bond_ks`` defaults to ``bond_kn``, ``shear_strength`` to ``normal_strength`` (no shear
    arises). ``kn``, ``ks``, ``mu``: the ordinary (unbonded) contact material, unused while
    the bond holds. dt defaults to ``t_break / (n + 0.5)`` with ``n = load_steps`` (raised, if
    needed, so that dt <= 0.02*pi*sqrt(m*/k) for the stiffer of the bond and the ordinary
    contact), so the last step before the break carries ``n/(n+0.5)`` of the strength and no
    step lands on the strength itself; steps defaults to about 1.5 times the steps to the
    break. No walls, damping or gravity; both disks tracked; every step recorded by default.
    """
    r = float(r)
    bond_kn = float(bond_kn)
    normal_strength = float(normal_strength)
    pull_speed = float(pull_speed)
    if not bond_kn > 0:
        raise ValueError("bonded_pair_tension: bond_kn = %r: must be > 0" % (bond_kn,))
    if not normal_strength > 0:
        raise ValueError("bonded_pair_tension: normal_strength = %r: must be > 0"
                         % (normal_strength,))
    if not pull_speed > 0:
        raise ValueError("bonded_pair_tension: pull_speed = %r: must be > 0" % (pull_speed,))
    bond_ks = bond_kn if bond_ks is None else float(bond_ks)
    shear_strength = normal_strength if shear_strength is None else float(shear_strength)
    t_break = normal_strength / (bond_kn * pull_speed)
    if dt is None:
        m = density * math.pi * r * r
        dt_stable = 0.02 * math.pi * math.sqrt(0.5 * m / max(bond_kn, series(kn, kn)))
        n_load = max(int(load_steps), int(math.ceil(t_break / dt_stable)))
        dt = t_break / (n_load + 0.5)
    if steps is None:
        steps = int(math.ceil(1.5 * t_break / dt)) + 1
    material = {"density": density, "kn": kn, "ks": ks, "mu": mu}
    bonds = {"pairs": [[0, 1]], "kn": bond_kn, "ks": bond_ks,
             "normal_strength": normal_strength, "shear_strength": shear_strength,
             "moment": bool(moment)}
    return _make_case([-r, r], [0.0, 0.0], [r, r], [-1, -1], material, [], dt, 0.0,
                      (0.0, 0.0), steps, record_every, [0, 1], vx=[0.0, pull_speed],
                      fixed=[True, True], bonds=bonds)


# ----------------------------------------------------------------------------------------
# validation and I/O
# ----------------------------------------------------------------------------------------

def _bad(field, value, why):
    v = repr(value)
    if len(v) > 200:
        v = v[:200] + "..."
    raise ValueError("case: %s = %s: %s" % (field, v, why))


def _num(field, v, lo=None, hi=None, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        _bad(field, v, "must be a number")
    f = float(v)
    if not math.isfinite(f):
        _bad(field, v, "must be finite")
    if lo is not None and (f < lo or (lo_open and f == lo)):
        _bad(field, v, "must be %s %r" % (">" if lo_open else ">=", lo))
    if hi is not None and f > hi:
        _bad(field, v, "must be <= %r" % (hi,))
    return f


def _int(field, v, lo=None):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        if isinstance(v, (float, np.floating)) and float(v).is_integer():
            v = int(v)
        else:
            _bad(field, v, "must be an integer")
    if lo is not None and v < lo:
        _bad(field, v, "must be >= %r" % (lo,))
    return int(v)


def _vec2(field, v):
    if not isinstance(v, (list, tuple, np.ndarray)) or len(v) != 2:
        _bad(field, v, "must be a pair [a, b]")
    return [_num("%s[%d]" % (field, k), v[k]) for k in range(2)]


def _require(field, d, keys):
    """d must be a dict holding every one of keys (named field.key when missing)."""
    if not isinstance(d, dict):
        _bad(field, d, "must be a dict")
    for key in keys:
        if key not in d:
            _bad(field + "." + key, None, "missing")
    return d


def _contact_properties(field, d):
    """kn > 0, ks >= 0 and mu >= 0 of a material or a wall."""
    _num(field + ".kn", d["kn"], lo=0.0, lo_open=True)
    _num(field + ".ks", d["ks"], lo=0.0)
    _num(field + ".mu", d["mu"], lo=0.0)


def _bool(field, v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)) and v in (0, 1):
        return bool(v)
    _bad(field, v, "must be true or false")


def _validate_fixed(disks, n, cl):
    fx = disks["fixed"]
    if not isinstance(fx, (list, tuple)):
        _bad("disks.fixed", fx, "must be a list")
    if len(fx) != n:
        _bad("disks.fixed (length)", len(fx), "length differs from disks.x (%d)" % n)
    flags = [_bool("disks.fixed[%d]" % k, v) for k, v in enumerate(fx)]
    first = {}
    for k, lab in enumerate(cl):
        lab = int(lab)
        if lab < 0:
            continue
        if lab not in first:
            first[lab] = k
        elif flags[k] != flags[first[lab]]:
            _bad("disks.fixed[%d]" % k, fx[k], "differs from disks.fixed[%d] = %r of the same "
                 "clump %d (a clump is fixed as a whole)" % (first[lab], fx[first[lab]], lab))


_BOND_KEYS = ("pairs", "kn", "ks", "normal_strength", "shear_strength", "moment", "kr")


def _validate_bonds(bonds, n, cl):
    if not isinstance(bonds, dict):
        _bad("bonds", bonds, "must be a dict")
    for key in bonds:
        if key not in _BOND_KEYS:
            _bad("bonds." + str(key), bonds[key], "unknown key (known: %s)" % ", ".join(_BOND_KEYS))
    _require("bonds", bonds, ("pairs", "kn", "ks", "normal_strength", "shear_strength"))
    _num("bonds.kn", bonds["kn"], lo=0.0, lo_open=True)
    _num("bonds.ks", bonds["ks"], lo=0.0)
    _num("bonds.normal_strength", bonds["normal_strength"], lo=0.0)
    _num("bonds.shear_strength", bonds["shear_strength"], lo=0.0)
    moment = _bool("bonds.moment", bonds.get("moment", False))
    if "kr" in bonds:
        _num("bonds.kr", bonds["kr"], lo=0.0)
        if not moment:
            _bad("bonds.kr", bonds["kr"], "given while bonds.moment is false (no moments)")
    pairs = bonds["pairs"]
    if not isinstance(pairs, (list, tuple)):
        _bad("bonds.pairs", pairs, "must be a list of [i, j]")
    seen = {}
    for b, pr in enumerate(pairs):
        f = "bonds.pairs[%d]" % b
        if not isinstance(pr, (list, tuple)) or len(pr) != 2:
            _bad(f, pr, "must be a pair [i, j] of disk indices")
        i = _int(f + "[0]", pr[0], lo=0)
        j = _int(f + "[1]", pr[1], lo=0)
        for k, d in ((0, i), (1, j)):
            if d >= n:
                _bad("%s[%d]" % (f, k), d, "no such disk (there are %d)" % n)
        if i == j:
            _bad(f, pr, "bonds a disk to itself")
        if int(cl[i]) >= 0 and int(cl[i]) == int(cl[j]):
            _bad(f, pr, "both disks are in clump %d (members of one clump cannot be bonded)"
                 % int(cl[i]))
        key = (min(i, j), max(i, j))
        if key in seen:
            _bad(f, pr, "duplicate of bonds.pairs[%d] = %r" % (seen[key], pairs[seen[key]]))
        seen[key] = b


def validate_case(case):
    """Check a case dict; raise ValueError naming the offending field and value."""
    if not isinstance(case, dict):
        _bad("case", case, "must be a dict")
    if case.get("format") != FORMAT:
        _bad("format", case.get("format"), "must be %r" % FORMAT)
    disks = _require("disks", case.get("disks"), ("x", "y", "r", "clump"))
    n = None
    for key in ("x", "y", "r", "clump", "vx", "vy", "omega"):
        if key not in disks:
            continue
        arr = disks[key]
        try:
            ln = len(arr)
        except TypeError:
            _bad("disks." + key, arr, "must be a list")
        if n is None:
            n = ln
        elif ln != n:
            _bad("disks.%s (length)" % key, ln, "length differs from disks.x (%d)" % n)
        for k in range(ln):  # a flat list of numbers: no nested lists, no true/false
            _num("disks.%s[%d]" % (key, k), arr[k])
    if n == 0:
        _bad("disks.x", disks["x"], "needs at least one disk")
    r = np.asarray(disks["r"], dtype=float)
    if np.any(r <= 0):
        k = int(np.nonzero(r <= 0)[0][0])
        _bad("disks.r[%d]" % k, disks["r"][k], "radius must be > 0")
    cl = np.asarray(disks["clump"])
    if not (np.issubdtype(cl.dtype, np.integer) or np.all(np.mod(cl, 1) == 0)):
        _bad("disks.clump", disks["clump"], "must hold integers")
    if np.any(cl < -1):
        k = int(np.nonzero(cl < -1)[0][0])
        _bad("disks.clump[%d]" % k, disks["clump"][k], "must be -1 or a label >= 0")
    if "fixed" in disks:
        _validate_fixed(disks, n, cl)
    if "bonds" in case:
        _validate_bonds(case["bonds"], n, cl)
    mat = _require("material", case.get("material"), ("density", "kn", "ks", "mu"))
    _num("material.density", mat["density"], lo=0.0, lo_open=True)
    _contact_properties("material", mat)
    walls = case.get("walls", [])
    if not isinstance(walls, list):
        _bad("walls", walls, "must be a list")
    for w, wall in enumerate(walls):
        f = "walls[%d]" % w
        _require(f, wall, ("point", "normal", "kn", "ks", "mu"))
        _vec2(f + ".point", wall["point"])
        nv = _vec2(f + ".normal", wall["normal"])
        if abs(math.hypot(nv[0], nv[1]) - 1.0) > 1e-9:
            _bad(f + ".normal", wall["normal"], "must be a unit vector")
        _contact_properties(f, wall)
        if "velocity" in wall:
            _vec2(f + ".velocity", wall["velocity"])
    _num("dt", case.get("dt"), lo=0.0, lo_open=True)
    _num("damping", case.get("damping", 0.0), lo=0.0, hi=1.0)
    _vec2("gravity", case.get("gravity", [0.0, 0.0]))
    _int("steps", case.get("steps"), lo=0)
    _int("record_every", case.get("record_every"), lo=1)
    track = case.get("track", [])
    if not isinstance(track, list):
        _bad("track", track, "must be a list")
    for k, t in enumerate(track):
        t = _int("track[%d]" % k, t, lo=0)
        if t >= n:
            _bad("track[%d]" % k, t, "no such disk (there are %d)" % n)
    return case


def _jsonable(o):
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    return o


def save_case(case, path):
    """Validate and write a case as JSON (atomically: temp file + os.replace)."""
    case = _jsonable(case)
    validate_case(case)
    atomic_write_text(path, json.dumps(case, indent=1) + "\n")


def load_case(path):
    """Read and validate a case file; returns the dict (lists, as stored)."""
    case = read_json(os.fspath(path))  # a file that is not JSON: InputFileError naming it
    validate_case(case)
    return case
