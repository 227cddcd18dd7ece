// The scene's constitutive model (SceneModel.hpp): frictional contacts between disks and with
// walls (Ip2_FrictMat_FrictMat_FrictPhys, Law2_ScGeom2D_FrictPhys_CundallStrack), parallel bonds
// between the clumps of a grain (docs/parallel-bond.md), their stiffness from suction
// (docs/suction.md) and the candidate effects E1-E5 (docs/effects.md). It owns the state of the
// last three; the per-step forces are InteractionLoop's. Every Scene gets one at construction.
#pragma once
#include <memory>
#include <utility>
#include <vector>
#include "../core/SceneModel.hpp"
#include "BondSet.hpp"
#include "Effects.hpp"
#include "Suction.hpp"

namespace rockfill {

class BondedClumpModel : public SceneModel {
public:
    static BondedClumpModel& of(Scene& s);
    static const BondedClumpModel& of(const Scene& s);

    // --- bonds ----------------------------------------------------------------------------
    BondSet bonds;
    // Bonds every pair of BondedClumpMat disks of different bodies of the same grain whose gap
    // is below tolerance * min(rA, rB); returns the number of new bonds.
    int bondGrains(Scene& s, double tolerance);
    // One bond between two given BondedClumpMat disks of different bodies (any gap); its grain
    // is the grain of disk a's body. Returns the bond index.
    int addBond(Scene& s, int diskA, int diskB);
    void addBonds(Scene& s, const std::vector<std::pair<int, int>>& pairs);  // all or nothing
    // Changes all bonds at once (negative: leave unchanged). Stiffness only when no suction map.
    void setBondProperties(Scene& s, double kn, double ks, double tensile, double shear);

    // --- suction [Pa]: changing it updates every bond's stiffness (when a map is set) and is
    // logged. Forces already stored in bonds and contacts are kept (incremental).
    double suction() const { return suction_; }
    void setSuction(Scene& s, double psi);
    void setSuctionMap(Scene& s, const SuctionStiffnessMap& m);
    void clearSuctionMap() { hasSuctionMap = false; }
    bool hasSuctionMap = false;
    SuctionStiffnessMap suctionMap;
    std::vector<SuctionChange> suctionLog;

    // --- effects -------------------------------------------------------------------------
    EffectParams effects;
    void setEffects(Scene& s, const EffectParams& e);
    // E2: advances the scene's lab time by dtLab, accumulating damage at the current bond
    // stresses (held constant over the increment, sub-stepped inside it); a bond whose stress
    // reaches its damaged strength breaks, logged at the lab time it broke, in tension or shear.
    // Returns how many broke.
    int advanceLabTime(Scene& s, double dtLab);

    // --- SceneModel ----------------------------------------------------------------------
    FrictPhys diskPairPhys(const Scene& s, int diskA, int diskB) const override;
    FrictPhys wallPairPhys(const Scene& s, int wall, int disk) const override;  // E4 on lateral walls
    FrictPhys materialPairPhys(const Material& a, const Material& b) const override;
    void keepContactForces(Scene& s, int material) const override;
    double contactRollingStiffness() const override;  // E5
    void addStiffness(const Scene& s, BodyStiffness& k) const override;
    void addForceMagnitudes(double& sum, long& count) const override;
    double elasticEnergy(const Scene& s) const override;
    void write(ByteWriter& w) const override;
    void read(ByteReader& r) override;
    void checkConsistent(const Scene& s, const ByteReader& r) const override;
    void rebuildIndices(const Scene& s) override;

private:
    // A new bond between disks a < b, with the current suction's stiffness kMap when a map is set.
    ParallelBond makeBond(const Scene& s, int a, int b, double kMap) const;
    void addedBonds(Scene& s);  // strength factors, index, time step check after bonds were added
    template <class Io, class Model>
    static void stateFields(Io& io, Model& m);
    double suction_ = 0.0;
};

}  // namespace rockfill
