"""The parameters the gap diagnosis varies (docs/diagnosis.md): the base calibration parameters
(study parameters, e.g. test.bond_strength) and the candidate effects (the switch parameter of
each of E1-E5, with a strength range starting at "off").

Each parameter maps to the unit interval, which is what the emulator and the optimiser see:
a calibration parameter linearly or in log10; a candidate's strength s in [0, hi] as s / hi.
The strength is the switch value except for two effects:
- E3's switch, weibullModulus m, is not a strength (m = 0 is off, a large m is almost no
  scatter), so s = 1/m: the range weibullModulus=M means m >= M, s in [0, 1/M];
- E1's weakeningLoss a leaves a flooded bond (1 - a) of its strength, so s = -log10(1 - a), the
  decades of strength lost: with the bond strength calibrated in log10, the flooded strength is
  then linear in the unit inputs, and a uniform design puts most runs where bonds fail on
  flooding (a > 0.6 for 69 % of a design up to a = 0.95, against 37 % uniform in a)."""
import math
from dataclasses import dataclass

import rockfill as rf

from rockfill.inputs.params import InputFileError, has_parameter, load_study

# The switch of each effect (docs/effects/README.md) and its default strength range on the
# calibrated model. E2 saturates from A = 1e-5 1/s on (study scale, DU50.2). E1's range reaches
# a = 0.95: at 32 grains its collapse on flooding is all-or-nothing from packing to packing, and
# up to a = 0.5 it moved a table by 1.8 standard errors at most (docs/results/diagnosis-validation.md).
SWITCHES = {"weakeningLoss": ("E1", 0.95), "corrosionRate": ("E2", 3e-5), "weibullModulus": ("E3", 2.0),
            "sideWallFriction": ("E4", 0.5), "rollingCoefficient": ("E5", 0.5)}
INVERSE = ("weibullModulus",)  # strength = 1 / value (its range is given as the smallest value)

# The calibrated reading's bond strength is a force per bond (data/study.json: 2258 N); the box
# spans it by a factor of about 2.2 each way, on a log scale.
DEFAULT_CALIBRATION = "test.bond_strength=1000:5000:log"
CALIBRATION_GROUPS = ("test",)  # the group the specimen builder does not read (specimen_cache.TEST_ONLY)


@dataclass(frozen=True)
class CalibrationParameter:
    name: str      # dotted study parameter (data/study.json), e.g. test.bond_strength
    lo: float
    hi: float
    log: bool = False

    def to_unit(self, v):
        if self.log:
            return (math.log10(v) - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u):
        if self.log:
            return 10 ** (math.log10(self.lo) + u * (math.log10(self.hi) - math.log10(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def describe(self):
        return f"{self.name} in [{self.lo:g}, {self.hi:g}]" + (" (log scale)" if self.log else "")


@dataclass(frozen=True)
class Candidate:
    name: str      # the effect's switch parameter (rockfill.EFFECT_PARAMETERS)
    hi: float      # the largest strength considered (strength 0 = off)

    @property
    def effect(self):
        return SWITCHES[self.name][0]

    @property
    def label(self):
        return f"{self.effect} {self.name}"

    def engine_value(self, strength):
        """The engine's parameter value for a strength >= 0 (0 = off)."""
        return value_of(self.name, strength)

    def strength_of(self, value):
        return strength_of(self.name, value)

    def describe_strength(self, s):
        """A strength in the parameter's own words (E3: the modulus m)."""
        if self.name in INVERSE:
            return "off" if s <= 0 else f"{self.name} = {1.0 / s:.3g}"
        return f"{self.name} = {self.engine_value(s):.3g}"

    def describe_interval(self, lo, hi):
        """A strength interval [lo, hi] in the parameter's own words."""
        if self.name in INVERSE:
            top = "inf" if lo <= 0 else f"{1.0 / lo:.3g}"
            return f"{self.name} in [{1.0 / hi:.3g}, {top}]" if hi > 0 else "off"
        return f"{self.name} in [{self.engine_value(lo):.3g}, {self.engine_value(hi):.3g}]"

    def describe_range(self):
        if self.name in INVERSE:
            return f"{self.name} >= {1.0 / self.hi:g} (strength 1/m in [0, {self.hi:g}])"
        if self.name in _SCALES:
            return (f"{self.name} in [0, {self.engine_value(self.hi):.3g}] (strength {_SCALES[self.name][2]} in "
                    f"[0, {self.hi:.3g}])")
        return f"{self.name} in [0, {self.hi:g}]"


# The switches whose strength is not their value (module docstring): (value -> strength,
# strength -> value, both for arguments > 0; the strength in words)
_SCALES = {"weibullModulus": (lambda m: 1.0 / m, lambda s: 1.0 / s, "1/m"),
           "weakeningLoss": (lambda a: -math.log10(1.0 - a), lambda s: 1.0 - 10.0 ** (-s), "-log10(1 - a)")}
_IDENTITY = (float, float, "")


def value_of(name, strength):
    """The switch value of a candidate at strength s >= 0 (0 = off)."""
    return _SCALES.get(name, _IDENTITY)[1](strength) if strength > 0 else 0.0


def strength_of(name, value):
    """The strength of a switch value (inverse of value_of; value < 1 for weakeningLoss)."""
    return _SCALES.get(name, _IDENTITY)[0](value) if value > 0 else 0.0


def _number(where, text):
    try:
        v = float(text)
    except ValueError:
        raise InputFileError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise InputFileError(f"{where}: {text!r} is not finite")
    return v


def parse_candidate(spec, where="--candidate"):
    """NAME, NAME=HI or NAME=0:HI (weibullModulus=M: m >= M). Errors name the candidate."""
    name, _, rng = spec.partition("=")
    name = name.strip()
    if name not in rf.EFFECT_PARAMETERS:
        raise InputFileError(f"{where} {spec!r}: unknown candidate {name!r}: the candidates are the effect "
                             f"switches {', '.join(SWITCHES)} (docs/effects/README.md)")
    if name not in SWITCHES:
        raise InputFileError(f"{where} {spec!r}: {name} shapes an effect but does not switch it on; name the "
                             f"switch ({', '.join(SWITCHES)}) and set shapes with --effect-setting")
    if not rng:
        return Candidate(name, strength_of(name, SWITCHES[name][1]))
    parts = rng.split(":")
    if name in INVERSE:
        if len(parts) != 1 or _number(f"{where} {name}", parts[0]) <= 0:
            raise InputFileError(f"{where} {spec!r}: give the smallest modulus, {name}=M with M > 0 (m >= M)")
        return Candidate(name, 1.0 / _number(f"{where} {name}", parts[0]))
    lo, hi = (("0", parts[0]) if len(parts) == 1 else parts) if len(parts) <= 2 else (None, None)
    if lo is None:
        raise InputFileError(f"{where} {spec!r}: a range is HI or 0:HI")
    if _number(f"{where} {name}", lo) != 0:
        raise InputFileError(f"{where} {spec!r}: the range must start at 0 (the effect off: the null of the test)")
    hi = _number(f"{where} {name}", hi)
    if hi <= 0:
        raise InputFileError(f"{where} {spec!r}: the upper end must be > 0")
    try:
        rf.Scene().setEffect(**{name: hi})  # the engine's own range check
    except ValueError as e:
        raise InputFileError(f"{where} {spec!r}: the upper end is outside the engine's range: {e}") from None
    return Candidate(name, strength_of(name, hi))


def parse_candidates(specs):
    out = [parse_candidate(s) for s in (specs or list(SWITCHES))]
    names = [c.name for c in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputFileError(f"--candidate {twice[0]}: given twice")
    return out


def parse_calibration(spec, p=None, where="--calibrate"):
    """NAME=LO:HI or NAME=LO:HI:log, NAME a dotted study parameter."""
    name, _, rng = spec.partition("=")
    name = name.strip()
    p = load_study() if p is None else p
    if not has_parameter(p, name) or name.split(".")[0] not in CALIBRATION_GROUPS \
            or name == "test.radius_multiplier":
        raise InputFileError(f"{where} {spec!r}: {name!r} is not a test parameter of data/study.json "
                             f"(e.g. test.friction; the others change the specimen, which every run shares)")
    parts = rng.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
        raise InputFileError(f"{where} {spec!r}: expected NAME=LO:HI or NAME=LO:HI:log")
    lo, hi = (_number(f"{where} {name}", x) for x in parts[:2])
    log = len(parts) == 3
    if not lo < hi or (log and lo <= 0):
        raise InputFileError(f"{where} {spec!r}: need LO < HI (and LO > 0 on a log scale)")
    return CalibrationParameter(name, lo, hi, log)


def parse_calibrations(specs, p=None):
    out = [parse_calibration(s, p) for s in (specs or [DEFAULT_CALIBRATION])]
    if not 1 <= len(out) <= 3:
        raise InputFileError("--calibrate: give one to three calibration parameters")
    return out


def parse_settings(items):
    """Fixed effect settings (shape parameters, e.g. weakeningSuction=5e6), checked by the engine."""
    from rockfill.inputs.params import parse_effects
    out = parse_effects(items)
    switched = sorted(set(out) & set(SWITCHES))
    if switched:
        raise InputFileError(f"--effect-setting {switched[0]}: a switch is a candidate, not a fixed setting")
    rf.Scene().setEffect(**out)
    return out
