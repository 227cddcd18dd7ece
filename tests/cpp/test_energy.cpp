// Energy: an undamped frictionless packing conserves kinetic + elastic energy; with damping
// and friction the running account (dissipation, work of walls) balances.
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include "PackingFixture.hpp"

using namespace rockfill;
using namespace rockfill::test;

TEST(Energy, UndampedPackingConservesEnergy) {
    Scene s;
    packingInBox(s, 100, 0.01, 0.5, frictMat(2000.0, 1e6, 0.0, 0.0), 7);
    standardEngines(s, 0.0);
    s.setDt(0.05 * s.criticalDt());
    s.trackEnergy = true;
    s.run(10);
    const double e0 = s.kineticEnergy() + s.elasticEnergy();
    double worst = 0.0;
    long contacts = 0;
    for (int k = 0; k < 100; ++k) {
        s.run(1000);
        const double e = s.kineticEnergy() + s.elasticEnergy();
        worst = std::max(worst, std::fabs(e - e0) / e0);
        for (const auto& c : s.contacts) contacts += c.touching;
    }
    EXPECT_LT(worst, 0.005);
    EXPECT_GT(contacts, 100);  // the disks did collide
}

TEST(Energy, BalanceWithDampingFrictionAndMovingWall) {
    Scene s;
    packingInBox(s, 100, 0.01, 0.5, frictMat(2000.0, 1e6, 1e6, 0.5), 11);
    s.setWallVelocity(3, Vec2(0.0, -0.05));  // the top wall compresses the packing
    standardEngines(s, 0.3, Vec2(0.0, -9.81));
    s.setDt(0.05 * s.criticalDt());
    s.trackEnergy = true;
    const double e0 = s.kineticEnergy() + s.elasticEnergy();
    s.run(40000);
    const double ek = s.kineticEnergy(), el = s.elasticEnergy();
    const auto& E = s.energy;
    EXPECT_GT(E.dampingDissipated, 0.1 * e0);
    EXPECT_GT(E.frictionDissipated, 0.0);
    EXPECT_GT(E.wallWork, 0.0);
    const double balance = ek + el + E.dampingDissipated + E.frictionDissipated - E.gravityWork - E.wallWork;
    const double scale = e0 + E.gravityWork + E.wallWork;
    EXPECT_NEAR(balance / scale, e0 / scale, 0.01);
}
