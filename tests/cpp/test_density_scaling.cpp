// Density scaling f: bodies move with inertial mass f m and moment of inertia f I under their
// true weight m g, so the critical step grows by sqrt(f), statics are unchanged, and the energy
// account (kinetic energy with the inertial masses) still balances.
#include <gtest/gtest.h>
#include <cmath>
#include <string>
#include "PackingFixture.hpp"
#include "core/Checkpoint.hpp"
#include "core/Error.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
constexpr double kG = 9.81;

// A disk of radius r resting (approximately) on a floor, under gravity; returns its body id.
int diskOnFloor(Scene& s, double r, double mu, double damping) {
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, mu));
    s.addWall(Vec2(0, 0), Vec2(0, 1), mat);
    const int d = s.addDisk(Vec2(0.0, r), r, mat);
    standardEngines(s, damping, Vec2(0.0, -kG));
    return d;
}
}  // namespace

TEST(DensityScaling, CriticalStepGrowsBySqrtF) {
    Scene s;
    packingInBox(s, 50, 0.01, 0.1, frictMat(2000.0, 1e6, 4e5, 0.5), 3);
    standardEngines(s, 0.0);
    const double dt1 = s.criticalDt();
    const int body1 = s.criticalStep().body;
    for (const double f : {2.5, 100.0, 1e4, 1e8}) {
        s.setDensityScaling(f);
        EXPECT_NEAR(s.criticalDt() / dt1, std::sqrt(f), 1e-12 * std::sqrt(f)) << "f = " << f;
        EXPECT_EQ(s.criticalStep().body, body1);
    }
}

// The weight is true, the inertia scaled: a free disk falls at g / f, and the work of gravity
// (m g per metre) goes into the kinetic energy 1/2 f m v^2.
TEST(DensityScaling, FreeDiskFallsAtGOverF) {
    const double f = 100.0;
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.5));
    const int d = s.addDisk(Vec2(0, 0), 0.01, mat);
    standardEngines(s, 0.0, Vec2(0.0, -kG));
    s.setDensityScaling(f);
    s.setDt(0.5 * s.criticalDt());
    s.trackEnergy = true;
    const int n = 1000;
    s.run(n);
    EXPECT_NEAR(s.bodies.vy[d] / (-kG / f * s.time), 1.0, 1e-9);
    EXPECT_NEAR(s.energy.gravityWork, s.bodies.mass[d] * kG * -s.bodies.y[d], 1e-12 * s.energy.gravityWork);
    // Leapfrog: the work leads the kinetic energy by (n + 1) / n.
    EXPECT_NEAR(s.kineticEnergy() / s.energy.gravityWork, double(n) / (n + 1), 1e-9);
}

// Rotation too: a disk spun on a floor slides, its contact force mu m g (true weight) speeding it
// up at mu g / f and spinning it down at mu m g r / (f I) = 2 mu g / (f r).
TEST(DensityScaling, SlidingDiskUnderTrueWeightAndScaledInertia) {
    const double f = 100.0, r = 0.01, mu = 0.5;
    Scene s;
    const int d = diskOnFloor(s, r, mu, 0.9);
    s.setDensityScaling(f);
    s.setDt(0.05 * s.criticalDt());
    s.run(5000);  // settle on the floor
    std::static_pointer_cast<NewtonIntegrator>(s.engines[3])->damping = 0.0;
    s.bodies.vy[d] = 0.0;
    s.setBodyVelocity(d, Vec2(), 10.0);
    s.run(200);  // the shear spring reaches mu Fn: sliding
    const double v0 = s.bodies.vx[d], w0 = s.bodies.omega[d], t0 = s.time;
    s.run(1000);
    const double t = s.time - t0;
    ASSERT_GT(s.bodies.omega[d] * r, -s.bodies.vx[d]);  // still sliding
    EXPECT_NEAR(std::fabs(s.bodies.vx[d] - v0) / t / (mu * kG / f), 1.0, 0.01);
    EXPECT_NEAR((w0 - s.bodies.omega[d]) / t / (2 * mu * kG / (f * r)), 1.0, 0.01);
}

// Statics do not depend on f: a disk pressed on a wall by its weight F = m g settles at the
// overlap F / k for f = 1 and f = 100.
TEST(DensityScaling, StaticOverlapIsUnchanged) {
    const double r = 0.01;
    double overlap[2];
    for (int i = 0; i < 2; ++i) {
        Scene s;
        const int d = diskOnFloor(s, r, 0.5, 0.7);
        s.setDensityScaling(i == 0 ? 1.0 : 100.0);
        s.setDt(0.5 * s.criticalDt());
        s.run(5000);
        ASSERT_EQ(s.wallContacts.size(), 1u);
        const double F = s.bodies.mass[d] * kG, k = s.wallContacts[0].phys.kn;
        overlap[i] = r - s.bodies.y[d];
        EXPECT_NEAR(overlap[i] / (F / k), 1.0, 1e-6) << "f = " << s.densityScaling();
        EXPECT_LT(std::fabs(s.bodies.vy[d]), 1e-9);
    }
    EXPECT_NEAR(overlap[1] / overlap[0], 1.0, 1e-6);
}

TEST(DensityScaling, OutOfRangeRefusedNamingTheParameter) {
    Scene s;
    s.setDensityScaling(7.0);
    for (const double v : {0.5, 0.0, -1.0, 1.01e8, std::nan(""), HUGE_VAL}) {
        try {
            s.setDensityScaling(v);
            ADD_FAILURE() << "densityScaling = " << v << " accepted";
        } catch (const InputError& e) {
            const std::string m = e.what();
            EXPECT_NE(m.find("densityScaling = " + str(v)), std::string::npos) << m;
            EXPECT_NE(m.find("[1, 100000000]"), std::string::npos) << m;
        }
        EXPECT_EQ(s.densityScaling(), 7.0);
    }
    EXPECT_NO_THROW(s.setDensityScaling(1.0));
    EXPECT_NO_THROW(s.setDensityScaling(1e8));
}

// Lowering f shortens the critical step: the run is checked before its next step, and stops if
// dt is now above it (or follows it with a time stepper).
TEST(DensityScaling, LoweringFChecksTheStepAgain) {
    Scene s;
    packingInBox(s, 30, 0.01, 0.01, frictMat(2000.0, 1e6, 1e6, 0.5), 5);
    standardEngines(s, 0.3);
    s.setDensityScaling(100.0);
    s.setDt(0.9 * s.criticalDt());  // 9 x the critical step at f = 1
    s.run(10);
    s.setDensityScaling(1.0);
    EXPECT_THROW(s.run(1), StabilityError);

    auto stepper = std::make_shared<GlobalStiffnessTimeStepper>();
    stepper->safety = 0.5;
    stepper->interval = 1000;  // not at this step: the re-check itself sets dt
    s.engines.insert(s.engines.begin() + 2, stepper);
    s.setDensityScaling(100.0);
    s.run(1);
    const double before = s.dt();
    s.setDensityScaling(4.0);
    s.run(1);
    EXPECT_NEAR(before / s.dt(), 5.0, 5e-3);  // sqrt(100 / 4), up to the disks' motion in a step
    EXPECT_NEAR(s.dt(), 0.5 * s.criticalDt(), 1e-3 * s.dt());
}

// A checkpoint keeps f: a restored run continues bit-identically.
TEST(DensityScaling, CheckpointKeepsF) {
    auto make = [](Scene& s) {
        packingInBox(s, 40, 0.01, 0.05, frictMat(2000.0, 1e6, 1e6, 0.5), 9);
        standardEngines(s, 0.3, Vec2(0.0, -kG));
        s.setDensityScaling(50.0);
        s.setDt(0.5 * s.criticalDt());
    };
    Scene ref;
    make(ref);
    ref.run(300);
    const std::string mid = Checkpoint::bytes(ref);
    ref.run(700);
    Scene again;
    Checkpoint::restoreBytes(again, mid, "memory", EngineRestore::Recreate);
    EXPECT_EQ(again.densityScaling(), 50.0);
    again.run(700);
    for (std::size_t b = 0; b < ref.bodies.size(); ++b) {
        EXPECT_EQ(again.bodies.x[b], ref.bodies.x[b]);
        EXPECT_EQ(again.bodies.vy[b], ref.bodies.vy[b]);
    }
    EXPECT_TRUE(Checkpoint::bytes(again) == Checkpoint::bytes(ref));
}

// Energy balance at f = 100 under gravity, with damping, friction and a moving wall (the
// velocities scaled by 1/sqrt(f), so the motion per step is that of Energy.* at f = 1): work =
// kinetic + elastic + dissipated at every check, the kinetic energy with the inertial masses.
TEST(DensityScaling, EnergyBalanceWithF100) {
    const double f = 100.0, slow = 1.0 / std::sqrt(f);
    Scene s;
    packingInBox(s, 100, 0.01, 0.5 * slow, frictMat(2000.0, 1e6, 1e6, 0.5), 11);
    s.setWallVelocity(3, Vec2(0.0, -0.05 * slow));
    standardEngines(s, 0.3, Vec2(0.0, -kG));
    s.setDensityScaling(f);
    s.setDt(0.05 * s.criticalDt());
    s.trackEnergy = true;
    const double e0 = s.kineticEnergy() + s.elasticEnergy();
    double worst = 0.0, maxKinetic = 0.0;
    for (int k = 0; k < 20; ++k) {
        s.run(2000);
        const auto& E = s.energy;
        const double balance = s.kineticEnergy() + s.elasticEnergy() + E.dampingDissipated + E.frictionDissipated -
                               E.gravityWork - E.wallWork;
        worst = std::max(worst, std::fabs(balance - e0) / (e0 + E.gravityWork + E.wallWork));
        maxKinetic = std::max(maxKinetic, s.kineticEnergy());
    }
    EXPECT_LT(worst, 0.01);
    EXPECT_GT(s.energy.dampingDissipated, 0.1 * e0);
    EXPECT_GT(s.energy.frictionDissipated, 0.0);
    EXPECT_GT(s.energy.gravityWork, 0.0);
    EXPECT_GT(maxKinetic, 0.1 * e0);  // the kinetic energy is a real part of the account
}
