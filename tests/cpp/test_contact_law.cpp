// Linear frictional contact against analytic results: head-on collision and Coulomb sliding.
#include <gtest/gtest.h>
#include <cmath>
#include "SceneFixture.hpp"

using namespace rockfill;
using namespace rockfill::test;

// Two equal disks, head on, no damping: a linear spring gives restitution 1 and a contact
// lasting pi*sqrt(m*/k), m* = m/2, k = kn/2 (two equal per-body stiffnesses in series).
TEST(ContactLaw, HeadOnCollisionRestitutionAndDuration) {
    Scene s;
    const double r = 0.01, rho = 2052.0, kn = 5e8, v = 0.5;
    const int mat = s.addMaterial(frictMat(rho, kn, 0.0, 0.0));
    const int a = s.addDisk(Vec2(0.0, 0.0), r, mat);
    const int b = s.addDisk(Vec2(2.0 * r + 1e-4, 0.0), r, mat);
    s.setBodyVelocity(a, Vec2(v, 0.0), 0.0);
    s.setBodyVelocity(b, Vec2(-v, 0.0), 0.0);
    standardEngines(s, 0.0);
    const double m = s.bodies.mass[a];
    const double tContact = M_PI * std::sqrt((m / 2.0) / (kn / 2.0));
    s.setDt(tContact / 2000.0);
    const double p0 = m * v - m * v;
    double tIn = -1.0, tOut = -1.0;
    for (int i = 0; i < 200000 && tOut < 0.0; ++i) {
        s.step();
        const bool touching = s.contacts.size() == 1 && s.contacts[0].touching;
        if (touching && tIn < 0.0) tIn = s.time - s.dt();  // forces first act during this step
        if (!touching && tIn >= 0.0) tOut = s.time - s.dt();
        const double p = s.bodies.mass[a] * s.bodies.vx[a] + s.bodies.mass[b] * s.bodies.vx[b];
        ASSERT_NEAR(p, p0, 1e-12 * m * v);
    }
    ASSERT_GT(tOut, 0.0);
    const double e = (s.bodies.vx[b] - s.bodies.vx[a]) / (2.0 * v);
    EXPECT_NEAR(e, 1.0, 1e-3);
    EXPECT_NEAR((tOut - tIn) / tContact, 1.0, 0.01);
}

// A disk sliding on a wall under gravity decelerates at mu*g. The wall is frictional and
// rough enough that the disk slides (rotation blocked, so it cannot roll).
TEST(ContactLaw, SlidingOnWallDeceleratesAtMuG) {
    Scene s;
    const double r = 0.01, mu = 0.3, g = 9.81, kn = 1e6;
    const int mat = s.addMaterial(frictMat(2000.0, kn, kn, mu));
    const int wm = s.addMaterial(frictMat(2000.0, kn, kn, mu));
    s.addWall(Vec2(0.0, 0.0), Vec2(0.0, 1.0), wm);
    const int d = s.addDisk(Vec2(0.0, r), r, mat);
    s.setBodyBlocked(d, BlockRot);
    standardEngines(s, 0.0, Vec2(0.0, -g));
    s.setDt(0.05 * s.criticalDt());
    // Settle vertically first (no horizontal motion), with damping.
    auto newton = std::static_pointer_cast<NewtonIntegrator>(s.engines.back());
    newton->damping = 0.9;
    s.run(20000);
    newton->damping = 0.0;
    s.setBodyVelocity(d, Vec2(1.0, 0.0), 0.0);
    s.bodies.vy[d] = 0.0;
    s.run(200);  // let the shear spring load up to the Coulomb limit
    const double v0 = s.bodies.vx[d], t0 = s.time;
    s.run(4000);
    const double decel = (v0 - s.bodies.vx[d]) / (s.time - t0);
    ASSERT_GT(s.bodies.vx[d], 0.0);  // still sliding
    EXPECT_NEAR(decel / (mu * g), 1.0, 0.01);
}

// Coulomb limit: the stored shear force never exceeds mu * Fn.
TEST(ContactLaw, ShearForceCappedByCoulomb) {
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.5));
    s.addWall(Vec2(0.0, 0.0), Vec2(0.0, 1.0), mat);
    const int d = s.addDisk(Vec2(0.0, 0.0099), 0.01, mat);
    s.setBodyBlocked(d, BlockX | BlockY | BlockRot);
    s.setBodyVelocity(d, Vec2(0.1, 0.0), 0.0);
    standardEngines(s, 0.0);
    EXPECT_TRUE(std::isinf(s.criticalDt()));  // a fully blocked body sets no limit
    s.setDt(1e-5);
    s.run(100);
    ASSERT_EQ(s.wallContacts.size(), 1u);
    const auto& k = s.wallContacts[0];
    EXPECT_NEAR(k.fn, 0.5e6 * 1e-4, 1e-9);
    EXPECT_NEAR(std::fabs(k.fs), 0.5 * k.fn, 1e-12);
    EXPECT_NEAR(k.force.x, -0.5 * k.fn, 1e-12);  // opposes the motion of the disk (+x)
}
