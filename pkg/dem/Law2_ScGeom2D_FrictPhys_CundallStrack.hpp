// Constitutive law: linear frictional contact (docs/linear-contact.md, Cundall & Strack 1979).
//   Fn = kn (un - un0) while > 0, else 0 (no tension); Fs <- Fs - ks dus; |Fs| <= mu Fn.
// un is the geometric overlap (the pair touches iff un > 0); un0 the pair's reference overlap,
// 0 unless a stiffness switch that keeps the forces set it (Scene::setMaterial,
// docs/linear-contact.md). With un0 = 0 this is Fn = kn un, bit for bit.
// The shear force is kept as its component along the current tangent t = (-ny, nx). In 2D that
// is exactly the stored shear vector rotated rigidly with the contact normal.
#pragma once
#include "../core/FrictPhys.hpp"
#include "ScGeom2D.hpp"

namespace rockfill {

struct ContactForce {
    Vec2 onB;               // force on body B (the disk, for a wall contact)
    double fn, fs;          // normal (>= 0) and shear components
    double slipDissipation; // energy dissipated by Coulomb slip in this step, J
};

struct Law2_ScGeom2D_FrictPhys_CundallStrack {
    // Normal force at overlap un of a pair with reference overlap un0.
    static inline double normalForce(const FrictPhys& p, double un, double un0) {
        const double u = un - un0;  // un - 0.0 is un exactly
        return u > 0.0 ? p.kn * u : 0.0;
    }
    // relVel: velocity of B relative to A at the contact point; fsPrev: stored shear component;
    // un0: the pair's reference overlap.
    static inline ContactForce go(const ScGeom2D& g, const FrictPhys& p, Vec2 relVel, double fsPrev, double un0, double dt) {
        ContactForce f;
        const Vec2 t = g.tangent();
        const double dus = dot(relVel, t) * dt;
        f.fn = normalForce(p, g.penetration, un0);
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
    // Elastic energy stored in the contact springs: with fn = kn (un - un0) the normal part is
    // 0.5 kn (un - un0)^2 = fn^2 / (2 kn).
    static inline double elasticEnergy(const FrictPhys& p, double fn, double fs) {
        double e = 0.5 * fn * fn / p.kn;
        if (p.ks > 0.0) e += 0.5 * fs * fs / p.ks;
        return e;
    }
};

}  // namespace rockfill
