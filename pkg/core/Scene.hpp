// The scene: bodies, walls, materials, interactions, the engine list, and time (YADE's Scene).
// What depends on the constitutive model (pair physics, bonds, suction, effects) is the
// SceneModel's, attached at construction (SceneModel.hpp; pkg/dem/BondedClumpModel.hpp).
#pragma once
#include <functional>
#include <memory>
#include <vector>
#include "Bodies.hpp"
#include "Energy.hpp"
#include "Engine.hpp"
#include "FrictPhys.hpp"
#include "Interactions.hpp"
#include "Material.hpp"
#include "SceneModel.hpp"
#include "VerletGrid.hpp"

namespace rockfill {

// The critical time step and the body that sets it (-1: no body).
struct CriticalStep {
    double dt;
    int body;
};

class Scene {
public:
    Scene();  // with the model of the registered factory (SceneModel.hpp)
    ~Scene();
    Scene(Scene&&) noexcept;
    Scene& operator=(Scene&&) noexcept;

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

    // Lab time [s], advanced by hold stages (the model's stress corrosion runs in it), separate
    // from the mechanical time; and the protocol's stage label. Both are copied into events.
    double labTime = 0.0;
    int stage = 0;

    // --- the constitutive model (SceneModel.hpp) ----------------------------------------
    SceneModel& model();
    const SceneModel& model() const;

    // Contact physics of a pair, from the model.
    FrictPhys diskPairPhys(int diskA, int diskB) const;
    FrictPhys wallPairPhys(int wall, int disk) const;

    // --- energy -------------------------------------------------------------------------
    bool trackEnergy = false;
    EnergyTotals energy;   // bond breakage energy in energy.bondBreakage
    double kineticEnergy() const;
    double elasticEnergy() const;  // of the contacts and the model's links (bonds)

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

    // Every pair's physics anew from the model (InteractionLoop, before a step with physDirty).
    void refreshPhys();
    void checkBody(int body) const;
    void checkWall(int wall) const;
    void checkMaterial(int m) const;
    void updateMemberPositions(std::size_t body);

private:
    friend struct Checkpoint;   // saves and restores the private state (Checkpoint.hpp)
    std::unique_ptr<SceneModel> model_;
    double dt_ = 1e-8;
    double densityScaling_ = 1.0;
};

}  // namespace rockfill
