// Physics functor for two BondedClumpMat disks: the frictional contact physics (as FrictMat)
// plus, when the pair is bonded, the parallel-bond geometry and properties:
//   R = lambda min(rA, rB), A = 2 R t, I = (2/3) R^3 t   (t = 1 m; docs/parallel-bond.md)
// Two materials combine as: stiffness the arithmetic mean, strengths and lambda the minimum.
#pragma once
#include <algorithm>
#include "../core/Material.hpp"
#include "ParallelBond.hpp"

namespace rockfill {

struct Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys {
    static inline ParallelBond makeBond(const Material& ma, const Material& mb, double ra, double rb) {
        ParallelBond p;
        const double lambda = std::min(ma.bond.radiusMultiplier, mb.bond.radiusMultiplier);
        p.radius = lambda * std::min(ra, rb);
        p.area = 2.0 * p.radius;
        p.inertia = (2.0 / 3.0) * p.radius * p.radius * p.radius;
        p.kn = 0.5 * (ma.bond.kn + mb.bond.kn);
        p.ks = 0.5 * (ma.bond.ks + mb.bond.ks);
        p.knRatio = p.ks / p.kn;
        p.tensile = std::min(ma.bond.tensile, mb.bond.tensile);
        p.shear = std::min(ma.bond.shear, mb.bond.shear);
        return p;
    }
};

}  // namespace rockfill
