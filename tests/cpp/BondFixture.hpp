// Two disks, each its own body, touching, in one grain and bonded: A is held fixed, B moves
// with a prescribed velocity (both with all degrees of freedom blocked), so the bond's
// displacement history is set exactly.
#pragma once
#include <cmath>
#include "SceneFixture.hpp"

namespace rockfill::test {

inline Material bondedMat(double bondKn, double bondKs, double tensile, double shear, double lambda = 0.5) {
    Material m = frictMat(2000.0, 1e7, 1e7, 0.5);
    m.type = MaterialType::BondedClumpMat;
    m.bond.kn = bondKn;
    m.bond.ks = bondKs;
    m.bond.tensile = tensile;
    m.bond.shear = shear;
    m.bond.radiusMultiplier = lambda;
    return m;
}

inline std::shared_ptr<InteractionLoop> bondedEngines(Scene& s) {
    standardEngines(s, 0.0);
    auto loop = std::static_pointer_cast<InteractionLoop>(s.engines[2]);
    loop->physFunctors.push_back(FunctorKind::Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys);
    loop->lawFunctors.push_back(FunctorKind::Law2_ScGeom2D_BondedClumpPhys_ParallelBond);
    return loop;
}

struct BondedPair {
    Scene s;
    double r = 0.01;
    int a = -1, b = -1;
    explicit BondedPair(const Material& m) {
        const int mat = s.addMaterial(m);
        a = s.addDisk(Vec2(0.0, 0.0), r, mat);
        b = s.addDisk(Vec2(2.0 * r, 0.0), r, mat);
        s.setBodyGrain(a, 0);
        s.setBodyGrain(b, 0);
        s.setBodyBlocked(a, BlockX | BlockY | BlockRot);
        s.setBodyBlocked(b, BlockX | BlockY | BlockRot);
        bondedEngines(s);
        model(s).bondGrains(s, 0.01);
    }
    const ParallelBond& bond() const { return model(s).bonds.list.at(0); }
};

}  // namespace rockfill::test
