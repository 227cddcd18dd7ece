"""An analytic stand-in for the DEM with the evaluator interface of diagnosis.runs (for the test
suite and for trying the pipeline in seconds). Not physics: a log-linear oedometer model whose
parameters play the roles the diagnosis expects.

- The normal compression line bends at a clastic yield stress sigma_y that grows with the bond
  strength (the calibration parameter test.bond_strength); compressibility per log cycle goes
  from KAPPA below it to LAMBDA above it, wetter specimens a little (WET_GAIN) more compressible.
- Unloading and reloading below the largest stress so far are elastic (KAPPA_E per log cycle).
- E1 weakeningLoss a: sigma_y times 1 - a exp(-psi / 10 MPa): collapse on wetting.
- E2 corrosionRate A: creep A * C_CREEP * exp(-psi / 10 MPa) per log cycle of stage time.
- E3 weibullModulus m: a wider, earlier bend (width and sigma_y scaled by 1/m).
- E4 sideWallFriction mu: the stress is carried as sigma (1 - 0.6 mu): the same as a change of
  sigma_y, so the calibration absorbs it exactly (a candidate that cannot be told apart).
- E5 rollingCoefficient: moves nothing the readings see (a candidate that is not testable).
- Seed noise: a per-seed factor on all strains (log-normal, s.d. SEED_SD) and a small jitter."""
import math

import numpy as np
from scipy import integrate, stats

import rockfill as rf

from rockfill.inputs import params
from rockfill.diagnosis.model.runs import sub_protocol
from rockfill.diagnosis.model.twin import carried

KAPPA, LAMBDA, KAPPA_E = 1.0e-3, 8.0e-3, 0.6e-3   # strain per log10 cycle of stress
WIDTH = 0.12                                      # width of the bend, log10 cycles
C_CREEP = 0.05                                    # creep per log cycle of time, per unit A
SEED_SD, JITTER = 0.05, 1.5e-5
BOND_REF, SIGMA_Y_REF = 1e7, 300.0                # sigma_y = 300 kPa at a bond strength of 1e7 Pa
PSI_REF = 10e6
CALIBRATION = "test.bond_strength=2e6:3e7:log"     # the stand-in's calibration box (its own bond scale)
WET_GAIN = 0.03                                   # wetter specimens are 3 % more compressible


def _compressibility(log_s, log_sy, width, wet):
    return (KAPPA + (LAMBDA - KAPPA) * stats.norm.cdf((log_s - log_sy) / width)) * (1 + WET_GAIN * wet)


def ncl_strain(sigma_kPa, sigma_y, width, wet):
    """Strain on the normal compression line from 1 kPa to sigma (integral over log10 stress)."""
    grid = np.linspace(0.0, math.log10(max(sigma_kPa, 1.0)), 200)
    c = _compressibility(grid, math.log10(sigma_y), width, wet)
    return float(integrate.trapezoid(c, grid))


class SyntheticModel:
    """The state of one synthetic specimen walked along a protocol."""

    def __init__(self, calibration, effects, seed):
        self.bond = calibration.get("test.bond_strength", BOND_REF)
        self.e = dict(effects)
        rng = np.random.default_rng(1000 + int(seed))
        self.factor = math.exp(SEED_SD * rng.standard_normal())
        self.rng = rng

    def sigma_y(self, psi):
        sy = SIGMA_Y_REF * math.sqrt(self.bond / BOND_REF) / (1 - 0.6 * self.e.get("sideWallFriction", 0.0))
        m = self.e.get("weibullModulus", 0.0)
        if m > 0:
            sy /= 1 + 1.0 / m
        return sy * (1 - self.e.get("weakeningLoss", 0.0) * math.exp(-psi / PSI_REF))

    def width(self):
        m = self.e.get("weibullModulus", 0.0)
        return WIDTH * (1 + (2.0 / m if m > 0 else 0.0))

    def creep_rate(self, psi):
        return self.e.get("corrosionRate", 0.0) * C_CREEP * math.exp(-psi / PSI_REF)

    def run(self, protocol):
        """Strain at seating and after each stage."""
        rh = protocol["initial"]["relative_humidity"]
        sigma = smax = protocol["initial"]["stress"] / 1e3
        plastic = self._plastic(smax, rh)
        creep, clock = 0.0, 0.0
        base = plastic
        out = [0.0]
        for st in protocol["stages"]:
            rh = st.get("relative_humidity", rh)
            if "stress" in st:
                sigma, clock = st["stress"] / 1e3, 0.0
            smax = max(smax, sigma)
            plastic = max(plastic, self._plastic(smax, rh))
            hours = st.get("hours", 0.0)
            psi = rf.kelvinSuction(rh)
            creep += self.creep_rate(psi) * (math.log10(1 + clock + hours) - math.log10(1 + clock))
            clock += hours
            elastic = KAPPA_E * math.log10(smax / sigma)
            out.append(self.factor * (plastic - base + creep - elastic))
        return np.array(out)

    def _plastic(self, smax, rh):
        psi = rf.kelvinSuction(rh)
        return ncl_strain(smax, self.sigma_y(psi), self.width(), math.exp(-psi / PSI_REF))


def synthetic_evaluator(requests):
    """The evaluator interface: eps_v (and stand-ins for e, sigma_v, breakage) at the points."""
    out = []
    for r in requests:
        protocol = params.load_protocol(r.test)
        run, rows = sub_protocol(protocol, r.points)
        model = SyntheticModel(dict(r.calibration), r.effect_values(), r.seed)
        jitter = JITTER * model.rng.standard_normal(len(rows)) * (np.array(rows) > 0)  # eps_v is 0 at seating
        eps = model.run(run)[rows] + jitter
        targets = _targets(run)[rows]
        out.append({"eps_v": eps, "e": 0.6 - 1.6 * eps, "sigma_v_kPa": targets,
                    "broken_fraction": np.zeros(len(rows))})
    return out


def _targets(protocol):
    return np.array([carried(protocol, i, "stress") for i in range(len(protocol["stages"]) + 1)]) / 1e3
