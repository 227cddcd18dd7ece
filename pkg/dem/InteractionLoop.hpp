// The interaction loop (YADE's InteractionLoop): for every potential contact, the geometry
// functor (Ig2), the physics made at pair creation (Ip2) and the constitutive law (Law2), then
// the per-body force sum. The functor lists are checked once against the scene, so that the
// inner loops are direct, inlined calls with no virtual dispatch.
#pragma once
#include <string>
#include <vector>
#include "../core/Engine.hpp"

namespace rockfill {

class BondedClumpModel;
class BondSet;
struct EffectParams;

enum class FunctorKind {
    Ig2_Disk_Disk_ScGeom2D,
    Ig2_Wall_Disk_ScGeom2D,
    Ip2_FrictMat_FrictMat_FrictPhys,
    Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys,
    Law2_ScGeom2D_FrictPhys_CundallStrack,
    Law2_ScGeom2D_BondedClumpPhys_ParallelBond,
};
const char* functorName(FunctorKind k);

class InteractionLoop : public Engine {
public:
    std::vector<FunctorKind> geomFunctors, physFunctors, lawFunctors;
    void action(Scene& s) override;
    std::string className() const override { return "InteractionLoop"; }
    // Throws InputError naming the first pair of shapes or materials no functor handles.
    void checkDispatch(const Scene& s) const;

private:
    bool has(const std::vector<FunctorKind>& v, FunctorKind k) const;
    template <bool Energy, bool Rolling>
    void contactForces(Scene& s, const EffectParams& effects);
    void bondForces(Scene& s, BondedClumpModel& model);
    void sumBodyForces(Scene& s, const BondSet& bonds);
    std::size_t checkedBodies_ = std::size_t(-1), checkedWalls_ = std::size_t(-1), checkedBonds_ = std::size_t(-1);
};

}  // namespace rockfill
