"""rockfill: a 2D discrete-element engine for crushable rockfill, in YADE's idiom.

    import rockfill as rf
    S = rf.Scene()
    mat = S.addMaterial(rf.FrictMat(density=2052, kn=5e8, ks=5e8, mu=0.5))
    S.addDisk(0.0, 0.0, 0.01, mat)
    S.engines = rf.defaultEngines(damping=0.7, gravity=(0, -9.81))
    S.dt = 0.5 * S.criticalDt()
    S.run(1000)

The engine is C++ (module ``_rockfill``); this package adds keyword constructors and numpy
views so that no Python loop over bodies is ever needed.
"""
import os as _os

import numpy as _np

try:  # an installed copy: the checkout it was installed from (written by cmake --install)
    from rockfill._installed import CHECKOUT as _CHECKOUT
except ImportError:  # the checkout itself: the compiled module is in its build tree
    _CHECKOUT = _os.path.dirname(_os.path.dirname(_os.path.dirname(_os.path.abspath(__file__))))
    __path__.append(_os.path.join(_CHECKOUT, "build", "python", "rockfill"))

try:
    from rockfill import _rockfill as _rf
except ImportError as _e:  # pragma: no cover - message for users who forgot to build
    raise ImportError(
        "rockfill's compiled module _rockfill is missing; build it first: "
        "bash scripts/build.sh (see README.md)") from _e

__version__ = "0.1.0"

setNumThreads = _rf.setNumThreads
numThreads = _rf.numThreads
StabilityError = _rf.StabilityError  # a RuntimeError: the stability guard stopped a run (docs/checkpoint.md)

# Blocked degrees of freedom (YADE's blockedDOFs in the plane).
BLOCK_X, BLOCK_Y, BLOCK_ROT = 1, 2, 4


def _apply(obj, kw):
    """Set keyword attributes, refusing names the object does not have (as YADE does)."""
    for k, v in kw.items():
        if k.startswith("_") or not hasattr(obj, k):
            raise AttributeError(f"{type(obj).__name__} has no attribute '{k}'")
        setattr(obj, k, v)


class FrictMat(_rf.Material):
    """Linear frictional material: density [kg/m^3], kn, ks [N/m per body], mu [-]."""

    _type = _rf.MaterialType.FrictMat
    _fields = ("density", "kn", "ks", "mu")

    def __init__(self, **kw):
        super().__init__()
        self.type = self._type
        unknown = set(kw) - set(self._fields)
        if unknown:
            raise AttributeError(f"{type(self).__name__} has no attribute '{sorted(unknown)[0]}' "
                                 f"(it has {', '.join(self._fields)})")
        _apply(self, kw)
        self.validate()

    def __repr__(self):
        return f"{type(self).__name__}(" + ", ".join(f"{k}={getattr(self, k)!r}" for k in self._fields) + ")"


class BondedClumpMat(FrictMat):
    """A FrictMat whose disks, in different clumps of one grain, can be joined by parallel
    bonds: bondKn, bondKs [Pa/m] (stress per displacement), bondTensile, bondShear [Pa]
    (strengths), radiusMultiplier [-] (bond radius = radiusMultiplier * min(rA, rB))."""

    _type = _rf.MaterialType.BondedClumpMat
    _fields = FrictMat._fields + ("bondKn", "bondKs", "bondTensile", "bondShear", "radiusMultiplier")


def _as_material(m):
    """A material read back from the scene, as the class the user made it with."""
    cls = BondedClumpMat if m.type == _rf.MaterialType.BondedClumpMat else FrictMat
    return cls(**{k: getattr(m, k) for k in cls._fields})


EFFECT_NAMES = {
    "E1": ("weakeningLoss", "weakeningSuction"),
    "E2": ("corrosionRate", "corrosionExponent", "corrosionThreshold", "corrosionSuction"),
    "E3": ("weibullModulus", "weibullSize", "weibullSeed"),
    "E4": ("sideWallFriction",),
    "E5": ("rollingCoefficient", "rollingStiffness"),
}
EFFECT_PARAMETERS = tuple(p for names in EFFECT_NAMES.values() for p in names)

SuctionStiffnessMap = _rf.SuctionStiffnessMap
kelvinSuction = _rf.kelvinSuction
relativeHumidityFromSuction = _rf.relativeHumidityFromSuction


def _engine(base, doc):
    class E(base):
        __doc__ = doc

        def __init__(self, **kw):
            base.__init__(self)
            _apply(self, kw)

    E.__name__ = E.__qualname__ = base.__name__
    return E


ForceResetter = _engine(_rf.ForceResetter, "Zeroes body and wall forces each step.")
GridCollider = _engine(_rf.GridCollider,
                       "Cell-grid collider with a Verlet margin (verletDist > 0 in m, < 0 a fraction of the mean radius).")
NewtonIntegrator = _engine(_rf.NewtonIntegrator,
                           "Leapfrog integrator with Cundall local damping (damping) and gravity (gx, gy).")
GlobalStiffnessTimeStepper = _engine(_rf.GlobalStiffnessTimeStepper,
                                     "Keeps dt = safety * criticalDt, updated every interval steps and at each pair rebuild.")
PyRunner = _engine(_rf.PyRunner, "Calls command (a callable or code string) every iterPeriod steps.")
OedometerServo = _engine(_rf.OedometerServo,
                         "Top and bottom walls servo-controlled to targetStress [Pa], speed <= maxVelocity [m/s].")
StabilityGuard = _engine(_rf.StabilityGuard,
                         "Stops a run with StabilityError on NaN/inf, dt above critical, runaway speed, overlap beyond "
                         "maxOverlap or energy growth; checked every interval steps (docs/checkpoint.md).")
InteractionLoop = _rf.InteractionLoop
Ig2_Disk_Disk_ScGeom2D = _rf.Ig2_Disk_Disk_ScGeom2D
Ig2_Wall_Disk_ScGeom2D = _rf.Ig2_Wall_Disk_ScGeom2D
Ip2_FrictMat_FrictMat_FrictPhys = _rf.Ip2_FrictMat_FrictMat_FrictPhys
Law2_ScGeom2D_FrictPhys_CundallStrack = _rf.Law2_ScGeom2D_FrictPhys_CundallStrack
Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys = _rf.Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys
Law2_ScGeom2D_BondedClumpPhys_ParallelBond = _rf.Law2_ScGeom2D_BondedClumpPhys_ParallelBond


def defaultEngines(damping=0.7, gravity=(0.0, 0.0), verletDist=-0.5, timeStepper=None):
    """The usual engine list: reset, collide, interact, integrate (and a time stepper if asked,
    ``timeStepper=0.8`` meaning dt = 0.8 * criticalDt kept up to date)."""
    engines = [ForceResetter(), GridCollider(verletDist=verletDist)]
    if timeStepper is not None:
        engines.append(GlobalStiffnessTimeStepper(safety=timeStepper))
    engines += [
        InteractionLoop([Ig2_Disk_Disk_ScGeom2D(), Ig2_Wall_Disk_ScGeom2D()],
                        [Ip2_FrictMat_FrictMat_FrictPhys(), Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys()],
                        [Law2_ScGeom2D_FrictPhys_CundallStrack(), Law2_ScGeom2D_BondedClumpPhys_ParallelBond()]),
        NewtonIntegrator(damping=damping, gravity=tuple(gravity)),
    ]
    return engines


def _f64(a, name):
    a = _np.ascontiguousarray(a, dtype=_np.float64).ravel()
    if not _np.all(_np.isfinite(a)):
        bad = int(_np.flatnonzero(~_np.isfinite(a))[0])
        raise ValueError(f"{name}[{bad}] = {a[bad]!r}: must be a finite number")
    return a


# Table columns, defined once in C++ next to each record type.
BOND_COLUMNS = _rf.BOND_COLUMNS
BREAK_COLUMNS = _rf.BREAK_EVENT_COLUMNS
BREAK_MODES = {1: "tension", 2: "shear"}
INT_COLUMNS = {"a", "b", "grain", "intact", "iter", "stage", "bond", "mode", "wall", "disk"}


def _table(raw, columns):
    t = _np.frombuffer(raw, dtype=_np.float64).reshape(-1, len(columns))
    return {k: (t[:, i].astype(_np.int64) if k in INT_COLUMNS else t[:, i].copy()) for i, k in enumerate(columns)}


CONTACT_COLUMNS = _rf.CONTACT_COLUMNS
WALL_CONTACT_COLUMNS = _rf.WALL_CONTACT_COLUMNS


def _column_view(array, name, integer=False):
    """A Scene method returning one column of the disk or body array (a copy; int64 if integer)."""
    def view(self):
        a = getattr(self, array)(name)
        return a.astype(_np.int64) if integer else a.copy()
    view.__name__ = name
    return view


def _pair_view(array, x, y):
    """A Scene method returning two columns of the disk or body array as an (n, 2) array."""
    def view(self):
        return _np.column_stack([getattr(self, array)(x), getattr(self, array)(y)])
    view.__name__ = x + y
    return view


class Scene(_rf.Scene):
    """A 2D DEM scene (YADE's Scene/Omega): materials, bodies (free disks and clumps), walls,
    interactions, engines and time. Disk ids and body ids are separate: a free disk is one
    body with one disk, a clump one body with several member disks."""

    # ---- building
    def appendClumped(self, centres, radii, material):
        """YADE's appendClumped: returns (bodyId, [diskIds])."""
        c = _np.asarray(centres, dtype=float).reshape(-1, 2)
        b = self.addClump(list(c[:, 0]), list(c[:, 1]), [float(r) for r in radii], material)
        first, n = self.bodyMembers(b)
        return b, list(range(first, first + n))

    def addDisks(self, x, y, r, material):
        """Many free disks at once; returns their body ids (int array)."""
        x, y, r = _f64(x, "x"), _f64(y, "y"), _f64(r, "r")
        ids = self._addBodies(x, y, r, _np.full(x.size, -1.0), int(material))
        return _np.frombuffer(ids, dtype=_np.float64).astype(_np.int64)

    def addClumps(self, x, y, r, clump, material):
        """Many clumps at once: disks with equal consecutive labels in ``clump`` form one
        clump (label < 0: a free disk). Returns the body ids."""
        x, y, r, lab = _f64(x, "x"), _f64(y, "y"), _f64(r, "r"), _f64(clump, "clump")
        ids = self._addBodies(x, y, r, lab, int(material))
        return _np.frombuffer(ids, dtype=_np.float64).astype(_np.int64)

    # ---- numpy views (copies)
    def _disk(self, name):
        return _np.frombuffer(self._diskArray(name), dtype=_np.float64)

    def _body(self, name):
        return _np.frombuffer(self._bodyArray(name), dtype=_np.float64)

    diskPositions = _pair_view("_disk", "x", "y")
    diskRadii = _column_view("_disk", "r")
    diskBodies = _column_view("_disk", "body", integer=True)
    diskMaterials = _column_view("_disk", "material", integer=True)
    bodyPositions = _pair_view("_body", "x", "y")
    bodyOrientations = _column_view("_body", "theta")
    bodyVelocities = _pair_view("_body", "vx", "vy")
    bodyAngularVelocities = _column_view("_body", "omega")
    bodyForces = _pair_view("_body", "fx", "fy")
    bodyTorques = _column_view("_body", "torque")
    bodyMasses = _column_view("_body", "mass")
    bodyInertias = _column_view("_body", "inertia")
    bodyNDisks = _column_view("_body", "nDisks", integer=True)
    bodyGrains = _column_view("_body", "grain", integer=True)

    def wallForces(self):
        return _np.array([self.wallForce(w) for w in range(self.nWalls)], dtype=float).reshape(-1, 2)

    def contacts(self, all=False):
        """Disk-disk contacts as a dict of arrays: a, b (disk ids), x, y (contact point),
        nx, ny (normal a->b), fn, fs (normal and shear force), fx, fy (force on b), kn, ks.
        Only touching pairs unless all=True (then potential pairs too)."""
        return _table(self._contactTable(bool(all)), CONTACT_COLUMNS)

    def wallContacts(self, all=False):
        """Wall-disk contacts: wall, disk, x, y, nx, ny, fn, fs, fx, fy (force on the disk), kn."""
        return _table(self._wallContactTable(bool(all)), WALL_CONTACT_COLUMNS)

    # ---- materials
    def getMaterial(self, mid):
        return _as_material(self.material(mid))

    # ---- bonded clumps
    def setBondState(self, fn, fs, moment, intact, damage):
        """Restore the force state of every bond (arrays in bond order), e.g. from a specimen file."""
        self._setBondState(_f64(fn, "fn"), _f64(fs, "fs"), _f64(moment, "moment"), _f64(intact, "intact"),
                           _f64(damage, "damage"))

    def addBonds(self, a, b):
        """Bond the given disk pairs (arrays of disk ids); all or nothing."""
        self._addBonds(_f64(a, "a"), _f64(b, "b"))

    def bonds(self):
        """All parallel bonds (intact and broken) as a dict of arrays: a, b (disks), grain,
        intact, x, y (bond point), nx, ny, fn (compression +), fs, moment, sigma, tau (peak
        stresses), kn, ks [Pa/m], tensile, shear [Pa], strengthFactor (E3), damage (E2), radius."""
        return _table(self._bondTable(), BOND_COLUMNS)

    def breakEvents(self):
        """The bond-break log: iter, time, labTime, stage, bond, a, b, grain, mode (1 tension,
        2 shear), x, y, sigma, tau, damage: one row per break, in order."""
        return _table(self._breakTable(), BREAK_COLUMNS)

    def fragmentLabels(self):
        """Fragment label of every body: connected components of bodies through intact bonds."""
        return _np.frombuffer(self._fragmentLabels(), dtype=_np.float64).astype(_np.int64)

    def fragments(self):
        """One row per fragment (bodies of a grain still joined by intact bonds): label, grain,
        nClumps, area [m^2] and equivalent diameter [m] (sqrt(4 area / pi))."""
        lab = self.fragmentLabels()
        grain = self.bodyGrains()
        disk_area = _np.pi * self.diskRadii() ** 2
        body_area = _np.bincount(self.diskBodies(), weights=disk_area, minlength=self.nBodies)
        n = int(lab.max()) + 1 if lab.size else 0
        area = _np.bincount(lab, weights=body_area, minlength=n)
        count = _np.bincount(lab, minlength=n)
        first = _np.full(n, -1, dtype=_np.int64)
        first[lab[::-1]] = _np.arange(lab.size)[::-1]
        return {"label": _np.arange(n), "grain": grain[first] if n else first, "nClumps": count, "area": area,
                "diameter": _np.sqrt(4 * area / _np.pi)}

    def setRelativeHumidity(self, rh, temperature=293.15):
        """Set the suction from a relative humidity (a fraction in (0, 1]) by Kelvin's law."""
        self.setSuction(kelvinSuction(rh, temperature))

    def setEffect(self, **kw):
        """Switch candidate effects on or off by parameter name (docs/effects.md), e.g.
        S.setEffect(weakeningLoss=0.3). Unknown names and out-of-range values raise."""
        e = self.effects
        for k, v in kw.items():
            if k not in EFFECT_PARAMETERS:
                raise ValueError(f"unknown effect parameter '{k}'; known: {', '.join(EFFECT_PARAMETERS)}")
            setattr(e, k, v)
        self.setEffects(e)

    def effectValues(self):
        e = self.effects
        return {k: getattr(e, k) for k in EFFECT_PARAMETERS}

    # ---- checkpoints (docs/checkpoint.md)
    def saveCheckpoint(self, path, data=b""):
        """Save the whole state (bodies, contacts, collider, bonds, suction, effects, time, engine
        settings) to `path`, atomically; `data`: bytes stored with it (a runner's own state)."""
        self._saveCheckpoint(_os.fspath(path), bytes(data))

    def restoreCheckpoint(self, path):
        """Restore this scene from a checkpoint; its engine list must be the file's (same classes in
        the same order: their settings are restored, the objects kept). Returns the stored data.
        A file of another version, truncated or corrupted raises ValueError and changes nothing."""
        return self._restoreCheckpoint(_os.fspath(path), False)

    @classmethod
    def loadCheckpoint(cls, path):
        """A new scene from a checkpoint, engines recreated (not possible for a PyRunner)."""
        S = cls()
        S._restoreCheckpoint(_os.fspath(path), True)
        return S

    def totalEnergy(self):
        """Kinetic + elastic + dissipated - external work (constant in an exact integration)."""
        e = self.energy()
        return e["kinetic"] + e["elastic"] + e["damping"] + e["friction"] - e["gravityWork"] - e["wallWork"]


def box(S, xmin, ymin, xmax, ymax, material):
    """Four walls around [xmin, xmax] x [ymin, ymax], normals inwards; returns the wall ids
    (left, right, bottom, top)."""
    return (S.addWall(xmin, 0.0, 1.0, 0.0, material), S.addWall(xmax, 0.0, -1.0, 0.0, material),
            S.addWall(0.0, ymin, 0.0, 1.0, material), S.addWall(0.0, ymax, 0.0, -1.0, material))


def repoRoot():
    """The checkout this package was loaded from, or that an installed copy was installed from."""
    return _CHECKOUT
