// The scene: bodies, walls, materials, interactions, the engine list, and time (YADE's Scene).
#pragma once
#include <functional>
#include <memory>
#include <utility>
#include <vector>
#include "../dem/Effects.hpp"
#include "../dem/FrictPhys.hpp"
#include "../dem/ParallelBond.hpp"
#include "../dem/Suction.hpp"
#include "Bodies.hpp"
#include "Energy.hpp"
#include "Engine.hpp"
#include "Interactions.hpp"
#include "Material.hpp"
#include "VerletGrid.hpp"

namespace rockfill {

// The critical time step and the body that sets it (-1: no body).
struct CriticalStep {
    double dt;
    int body;
};

class Scene {
public:
    // --- building ---------------------------------------------------------------------
    int addMaterial(const Material& m);
    // Replaces material `id` (same density). The pairs take the new physics before the next
    // step. keepContactForces: every touching disk-disk and wall-disk contact of a pair that
    // involves the material keeps its current normal force, Fn_old = kn_old (un - un0), by
    // getting the reference overlap un0 = un - Fn_old / kn_new (docs/linear-contact.md); the
    // shear force is incremental and kept either way. Without it, Fn = kn_new (un - un0).
    void setMaterial(int id, const Material& m, bool keepContactForces = false);
    const Material& material(int id) const;
    // A free disk; returns its rigid-body id. Its disk id is disks.size()-1.
    int addDisk(Vec2 centre, double radius, int material);
    // A rigid clump of member disks; returns the body id. Members get consecutive disk ids.
    int addClump(const std::vector<Vec2>& centres, const std::vector<double>& radii, int material);
    int addWall(Vec2 point, Vec2 normal, int material);
    void setBodyVelocity(int body, Vec2 v, double omega);
    void setBodyBlocked(int body, std::uint8_t mask);
    void setBodyGrain(int body, int grain);
    // Radius of a free disk (a body of one disk): its mass and inertia follow (radius expansion
    // during specimen generation). Refused for clump members.
    void setFreeDiskRadius(int disk, double radius);
    // YADE's unbalancedForce: mean |resultant force| on free bodies over mean |contact force|.
    double unbalancedForce() const;
    double coordinationNumber() const;  // 2 x touching disk-disk contacts between bodies / bodies
    void setWallVelocity(int wall, Vec2 v);
    void setWallPoint(int wall, Vec2 p);
    void setWallLateral(int wall, bool lateral);

    // --- running ----------------------------------------------------------------------
    std::vector<std::shared_ptr<Engine>> engines;
    void step();
    void run(long nSteps, const std::function<bool()>& interrupted = {});
    double dt() const { return dt_; }
    void setDt(double dt);            // refuses dt above the critical step
    void setDtUnchecked(double dt);   // the unsafe path (tests of the stability guard)
    // Critical step: min over bodies of sqrt(m/Kt) and sqrt(I/Kr), with Kt, Kr summed over the
    // body's current and potential contacts (the Verlet list). See docs/engine.md.
    double criticalDt();
    // The same over the current pair list and pair physics, without updating either (the
    // stability guard's check must not move a rebuild of the pair list).
    CriticalStep criticalStep() const;
    // Called when the pair list or pair physics changed: with autoDtSafety > 0 sets
    // dt = autoDtSafety * criticalDt, otherwise throws SimulationError if dt > criticalDt.
    void checkDtAfterPairsChanged();
    double autoDtSafety = 0.0;
    // Density scaling f (inertial mass scaling for quasi-static stages, as in PFC): every body
    // moves with inertial mass f m and moment of inertia f I (NewtonIntegrator, the critical
    // step, the kinetic energy) while its weight stays m g. Changing it has the time step
    // checked again before the next step. docs/engine.md.
    static constexpr double kMinDensityScaling = 1.0, kMaxDensityScaling = 1e8;
    double densityScaling() const { return densityScaling_; }
    void setDensityScaling(double f);
    double time = 0.0;
    long iter = 0;

    // --- bonded clumps (pkg/dem/BondedClumps.cpp) -----------------------------------------
    // Bonds every pair of BondedClumpMat disks of different bodies of the same grain whose gap
    // is below tolerance * min(rA, rB); returns the number of new bonds.
    int bondGrains(double tolerance);
    // One bond between two given BondedClumpMat disks of different bodies (any gap); its grain
    // is the grain of disk a's body. Returns the bond index.
    int addBond(int diskA, int diskB);
    void addBonds(const std::vector<std::pair<int, int>>& pairs);  // all or nothing
    // Changes all bonds at once (negative: leave unchanged). Stiffness only when no suction map.
    void setBondProperties(double kn, double ks, double tensile, double shear);
    std::vector<ParallelBond> bonds;
    std::vector<int> bondBodyStart, bondBodyEntry;   // body -> bonds (2k + side), like contacts
    std::vector<BondBreakEvent> breakEvents;
    long intactBonds() const;
    // Fragment label of every body: connected components of bodies through intact bonds.
    std::vector<int> fragmentLabels() const;

    // Suction [Pa] is a scene state; changing it updates every bond's stiffness (when a map
    // is set) and is logged. Forces already stored in bonds and contacts are kept (incremental).
    double suction() const { return suction_; }
    void setSuction(double psi);
    void setSuctionMap(const SuctionStiffnessMap& m);
    void clearSuctionMap();
    bool hasSuctionMap = false;
    SuctionStiffnessMap suctionMap;
    std::vector<SuctionChange> suctionLog;

    EffectParams effects;
    void setEffects(const EffectParams& e);
    // Undamaged strength factor of a bond: E3 factor times the E1 factor f1 of the current
    // suction (f1 is passed in so that loops evaluate it once).
    static double bondStrengthFactor(const ParallelBond& k, double f1) { return k.strengthFactor * f1; }
    // Strengths of a bond now: the E2 damage takes (1 - D) off both.
    static double bondTensileStrength(const ParallelBond& k, double f1) {
        return k.tensile * bondStrengthFactor(k, f1) * (1.0 - k.damage);
    }
    static double bondShearStrength(const ParallelBond& k, double f1) {
        return k.shear * bondStrengthFactor(k, f1) * (1.0 - k.damage);
    }
    // E2: advance lab time by dtLab, accumulating damage at the current bond stresses (held
    // constant over the increment, sub-stepped inside it); a bond whose stress reaches its
    // damaged strength breaks, logged at the lab time it broke, in tension or shear. Returns how
    // many broke.
    int advanceLabTime(double dtLab);
    double labTime = 0.0;   // s, advanced by hold stages; separate from the mechanical time
    int stage = 0;          // protocol stage label, copied into events
    void recordBreaks();    // moves this step's breaks into breakEvents (in bond order)

    // Contact physics of a pair, including E4 on lateral walls.
    FrictPhys diskPairPhys(int diskA, int diskB) const;
    FrictPhys wallPairPhys(int wall, int disk) const;

    // --- energy -------------------------------------------------------------------------
    bool trackEnergy = false;
    EnergyTotals energy;   // bond breakage energy in energy.bondBreakage
    double kineticEnergy() const;
    double elasticEnergy() const;

    // --- data (public for the kernels and the bindings; see Bodies.hpp) -------------------
    std::vector<Material> materials;
    DiskArrays disks;
    RigidBodyArrays bodies;
    std::vector<Wall> walls;
    std::vector<DiskContact> contacts;      // potential pairs, sorted by (a, b)
    std::vector<WallContact> wallContacts;  // potential pairs, sorted by (wall, disk)
    // Body -> contact list (CSR), rebuilt with the pairs: entry e >= 0 is disk contact e/2 with
    // the body on side e%2 (0: a, 1: b); e < 0 is wall contact -e-1.
    std::vector<int> bodyContactStart, bodyContactEntry;
    VerletGrid grid;
    bool physDirty = false;       // materials or the critical step changed: recompute pair physics
                                  // and check dt before the next step
    bool structureDirty = true;   // bodies or walls added: pairs must be rebuilt

    // Pair physics from the Ip2 functor set of the interaction loop; set by InteractionLoop.
    void refreshPhys();
    void checkBody(int body) const;
    void checkWall(int wall) const;
    void checkMaterial(int m) const;
    void updateMemberPositions(std::size_t body);

private:
    friend struct Checkpoint;   // saves and restores the private state (Checkpoint.hpp)
    void buildBondIndex();
    void refreshBondStrengthFactors();
    void recordBreak(std::size_t bond, double atLabTime);  // one of recordBreaks, at a given lab time
    double dt_ = 1e-8;
    double densityScaling_ = 1.0;
    double suction_ = 0.0;
};

}  // namespace rockfill
