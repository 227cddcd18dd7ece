// The stability guard: each criterion stops a run going wrong with a diagnostic naming the
// step and the bodies, before the state turns to garbage; an ordinary run passes, unchanged.
#include <gtest/gtest.h>
#include <cmath>
#include <limits>
#include <string>
#include "PackingFixture.hpp"
#include "dem/StabilityGuard.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
// A packing with the guard last in the engine list; `only` keeps one criterion (others off).
std::shared_ptr<StabilityGuard> guardedPacking(Scene& s, const char* only = nullptr) {
    packingInBox(s, 400, 0.005, 0.2, frictMat(2000.0, 1e6, 1e6, 0.5), 5);
    s.setWallVelocity(3, Vec2(0.0, -0.05));
    standardEngines(s, 0.7, Vec2(0.0, -9.81));
    auto g = std::make_shared<StabilityGuard>();
    g->interval = 10;
    if (only) {
        const std::string o = only;
        if (o != "time step") g->dtFactor = 0.0;
        if (o != "speed") g->maxStepFraction = 0.0;
        if (o != "overlap") g->maxOverlap = 0.0;
        if (o != "energy") g->energyGrowth = 0.0;
    }
    s.engines.push_back(g);
    s.setDt(0.5 * s.criticalDt());
    return g;
}

StabilityError runUntilStopped(Scene& s, long steps) {
    try {
        s.run(steps);
    } catch (const StabilityError& e) {
        return e;
    }
    ADD_FAILURE() << "the guard did not stop the run in " << steps << " steps";
    return StabilityError("", -1, "", {}, {});
}

bool stateFinite(const Scene& s) {
    for (std::size_t b = 0; b < s.bodies.size(); ++b)
        for (double v : {s.bodies.x[b], s.bodies.y[b], s.bodies.vx[b], s.bodies.vy[b], s.bodies.omega[b]})
            if (!std::isfinite(v)) return false;
    return true;
}
}  // namespace

TEST(StabilityGuard, OrdinaryRunPassesAndIsUnchanged) {
    Scene guarded, plain;
    guardedPacking(guarded);
    packingInBox(plain, 400, 0.005, 0.2, frictMat(2000.0, 1e6, 1e6, 0.5), 5);
    plain.setWallVelocity(3, Vec2(0.0, -0.05));
    standardEngines(plain, 0.7, Vec2(0.0, -9.81));
    plain.setDt(0.5 * plain.criticalDt());
    EXPECT_NO_THROW(guarded.run(3000));
    plain.run(3000);
    EXPECT_EQ(guarded.bodies.x, plain.bodies.x);
    EXPECT_EQ(guarded.bodies.vy, plain.bodies.vy);
    EXPECT_NO_THROW(checkStability(guarded));
}

TEST(StabilityGuard, InjectedNaNNamesTheBody) {
    Scene s;
    guardedPacking(s);
    s.run(20);
    s.bodies.vx[37] = std::numeric_limits<double>::quiet_NaN();
    const StabilityError e = runUntilStopped(s, 100);
    EXPECT_EQ(e.criterion, "non-finite");
    ASSERT_FALSE(e.bodies.empty());
    EXPECT_EQ(e.bodies[0], 37);
    EXPECT_EQ(e.iter, 20);  // the first check after the injection (the step being computed)
    const std::string msg = e.what();
    EXPECT_NE(msg.find("at step 20"), std::string::npos) << msg;
    EXPECT_NE(msg.find("body 37 (disk 37) at ("), std::string::npos) << msg;
}

TEST(StabilityGuard, TimeStepAboveCriticalStopsAtTheFirstCheck) {
    Scene s;
    guardedPacking(s);
    s.setDtUnchecked(5.0 * s.criticalDt());
    const StabilityError e = runUntilStopped(s, 100);
    EXPECT_EQ(e.criterion, "time step");
    EXPECT_EQ(e.iter, 0);
    EXPECT_EQ(e.bodies.size(), 1u);
    EXPECT_NE(std::string(e.what()).find("exceeds 1.1 x the critical step"), std::string::npos) << e.what();
    EXPECT_TRUE(stateFinite(s));
}

// A run made unstable (dt 3x critical) stops with a StabilityError while its state is still
// finite: no garbage reaches the outputs. (Whichever check sees it first: the guard's, or the
// scene's own time-step check when the blow-up forces a rebuild of the pair list.)
TEST(StabilityGuard, UnstableRunStopsBeforeTheStateIsGarbage) {
    Scene s;
    guardedPacking(s);
    s.run(50);
    auto& guard = static_cast<StabilityGuard&>(*s.engines.back());
    guard.dtFactor = 0.0;  // let the blow-up start
    s.setDtUnchecked(3.0 * s.criticalDt());
    const StabilityError e = runUntilStopped(s, 20000);
    EXPECT_FALSE(e.bodies.empty()) << e.what();
    EXPECT_TRUE(stateFinite(s)) << e.what();
    EXPECT_LT(e.iter, 200);
}

TEST(StabilityGuard, RunawaySpeedNamesTheBody) {
    Scene s;
    guardedPacking(s, "speed")->interval = 1;
    s.run(20);
    s.setBodyVelocity(12, Vec2(0.5 * s.disks.r[12] / s.dt(), 0.0), 0.0);
    const StabilityError e = runUntilStopped(s, 10);
    EXPECT_EQ(e.criterion, "speed");
    EXPECT_EQ(e.bodies.at(0), 12);
    EXPECT_EQ(e.iter, 20);
}

// Energy made from nothing: a disk between two walls, pushed off one of them by a tiny overlap
// and integrated with dt 5x critical (each contact then returns more energy than it took), the
// other checks off. It is caught while the disk has moved less than a hundredth of its radius.
TEST(StabilityGuard, EnergyGrowthCaught) {
    Scene s;
    const double r = 0.01;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.5));
    s.addWall(Vec2(0, 0), Vec2(1, 0), mat);
    s.addWall(Vec2(2 * r, 0), Vec2(-1, 0), mat);
    s.addDisk(Vec2(r - 1e-6 * r, 0), r, mat);
    standardEngines(s, 0.0);
    auto g = std::make_shared<StabilityGuard>();
    g->interval = 5;
    g->dtFactor = g->maxOverlap = g->maxStepFraction = 0.0;
    s.engines.push_back(g);
    s.setDtUnchecked(5.0 * s.criticalDt());
    const StabilityError e = runUntilStopped(s, 100);
    EXPECT_EQ(e.criterion, "energy") << e.what();
    EXPECT_EQ(e.bodies.at(0), 0);
    EXPECT_LT(std::fabs(s.bodies.x[0] - r), 1e-2 * r);
    EXPECT_NE(std::string(e.what()).find("energy made by the integration"), std::string::npos) << e.what();
}

TEST(StabilityGuard, OverlapNamesBothDisks) {
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.5));
    s.addDisk(Vec2(0, 0), 0.01, mat);
    s.addDisk(Vec2(0.012, 0), 0.01, mat);  // overlap 0.8 r
    standardEngines(s, 0.7);
    s.engines.push_back(std::make_shared<StabilityGuard>());
    s.setDt(0.1 * s.criticalDt());
    const StabilityError e = runUntilStopped(s, 10);
    EXPECT_EQ(e.criterion, "overlap");
    EXPECT_EQ(e.disks, (std::vector<int>{0, 1}));
    EXPECT_NE(std::string(e.what()).find("disks 0 and 1 overlap by 0.79"), std::string::npos) << e.what();
}

TEST(StabilityGuard, BadSettingsRefused) {
    StabilityGuard g;
    g.interval = 0;
    EXPECT_THROW(g.validate(), InputError);
    g.interval = 10;
    g.maxOverlap = std::nan("");
    EXPECT_THROW(g.validate(), InputError);
}
