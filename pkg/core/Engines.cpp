#include "Engines.hpp"
#include <algorithm>
#include "EngineRegistry.hpp"
#include "Error.hpp"

namespace rockfill {

namespace {
const EngineRegistration<ForceResetter> forceResetter([](auto&, auto&) {});
const EngineRegistration<GridCollider> gridCollider([](auto& io, auto& e) { io.pod(e.verletDist); });
const EngineRegistration<GlobalStiffnessTimeStepper> timeStepper([](auto& io, auto& e) { io.pods(e.safety, e.interval); });
}  // namespace

void ForceResetter::action(Scene& s) {
    std::fill(s.bodies.fx.begin(), s.bodies.fx.end(), 0.0);
    std::fill(s.bodies.fy.begin(), s.bodies.fy.end(), 0.0);
    std::fill(s.bodies.torque.begin(), s.bodies.torque.end(), 0.0);
    for (auto& w : s.walls) w.force = Vec2();
}

void GridCollider::action(Scene& s) {
    s.grid.verletDist = verletDist;
    if (s.grid.update(s)) s.checkDtAfterPairsChanged();
}

void GlobalStiffnessTimeStepper::action(Scene& s) {
    if (interval <= 0) throw InputError("GlobalStiffnessTimeStepper.interval = " + str(interval) + ": must be >= 1");
    requireRange("GlobalStiffnessTimeStepper.safety", safety, 1e-6, 1.0);
    s.autoDtSafety = safety;
    if (s.iter % interval == 0 || s.structureDirty) s.setDtUnchecked(safety * s.criticalDt());
}

}  // namespace rockfill
