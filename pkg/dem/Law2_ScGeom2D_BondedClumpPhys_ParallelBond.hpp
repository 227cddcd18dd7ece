// Constitutive law of the parallel bond (docs/parallel-bond.md), incremental from zero at creation:
//   dFn = kn A dun,   dFs = -ks A dus,   dM = -kn I dtheta
//   sigma_max = -Fn/A + |M| R / I   (tension positive),   tau_max = |Fs| / A
// Breaks in tension when sigma_max >= sigma_eff, else in shear when tau_max >= tau_eff. It acts
// in parallel with the linear frictional contact of the same pair.
#pragma once
#include <cmath>
#include "ParallelBond.hpp"

namespace rockfill {

struct Law2_ScGeom2D_BondedClumpPhys_ParallelBond {
    // normal: unit a -> b; relVel: velocity of b relative to a at the bond point; dOmega:
    // angular velocity of b minus that of a. Returns the break mode (NotBroken if intact).
    static inline BondBreakMode go(ParallelBond& k, Vec2 normal, double relVelN, double relVelT, double dOmega,
                                   double dt, double sigmaEff, double tauEff) {
        const double dun = -relVelN * dt;  // approach positive
        const double dus = relVelT * dt;
        k.fn += k.kn * k.area * dun;
        k.fs -= k.ks * k.area * dus;
        k.moment -= k.kn * k.inertia * dOmega * dt;
        const Vec2 t(-normal.y, normal.x);
        k.normal = normal;
        k.force = normal * k.fn + t * k.fs;
        k.sigma = -k.fn / k.area + std::fabs(k.moment) * k.radius / k.inertia;
        k.tau = std::fabs(k.fs) / k.area;
        if (k.sigma >= sigmaEff) return BrokenTension;
        if (k.tau >= tauEff) return BrokenShear;
        return NotBroken;
    }
    // Elastic energy stored in the bond springs.
    static inline double elasticEnergy(const ParallelBond& k) {
        double e = 0.5 * k.fn * k.fn / (k.kn * k.area) + 0.5 * k.moment * k.moment / (k.kn * k.inertia);
        if (k.ks > 0.0) e += 0.5 * k.fs * k.fs / (k.ks * k.area);
        return e;
    }
};

}  // namespace rockfill
