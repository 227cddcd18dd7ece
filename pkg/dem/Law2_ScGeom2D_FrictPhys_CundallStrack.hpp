// Constitutive law: linear frictional contact (SPEC 3.1, Cundall & Strack 1979).
//   Fn = kn un (no tension); Fs <- Fs - ks dus; |Fs| <= mu Fn.
// The shear force is kept as its component along the current tangent t = (-ny, nx). In 2D that
// is exactly the stored shear vector rotated rigidly with the contact normal.
#pragma once
#include "FrictPhys.hpp"
#include "ScGeom2D.hpp"

namespace rockfill {

struct ContactForce {
    Vec2 onB;               // force on body B (the disk, for a wall contact)
    double fn, fs;          // normal (>= 0) and shear components
    double slipDissipation; // energy dissipated by Coulomb slip in this step, J
};

struct Law2_ScGeom2D_FrictPhys_CundallStrack {
    // relVel: velocity of B relative to A at the contact point; fsPrev: stored shear component.
    static inline ContactForce go(const ScGeom2D& g, const FrictPhys& p, Vec2 relVel, double fsPrev, double dt) {
        ContactForce f;
        const Vec2 t = g.tangent();
        const double dus = dot(relVel, t) * dt;
        f.fn = p.kn * g.penetration;
        double fs = fsPrev - p.ks * dus;
        const double cap = p.mu * f.fn;
        f.slipDissipation = 0.0;
        if (std::fabs(fs) > cap) {
            const double capped = sgn(fs) * cap;
            // Work done by the friction force over the slip part of the increment.
            if (p.ks > 0.0) f.slipDissipation = std::fabs(capped * (fs - capped) / p.ks);
            fs = capped;
        }
        f.fs = fs;
        f.onB = g.normal * f.fn + t * fs;
        return f;
    }
    // Elastic energy stored in the contact springs.
    static inline double elasticEnergy(const FrictPhys& p, double fn, double fs) {
        double e = 0.5 * fn * fn / p.kn;
        if (p.ks > 0.0) e += 0.5 * fs * fs / p.ks;
        return e;
    }
};

}  // namespace rockfill
