// Clump mass properties against hand computation, and rigid-body rotation.
#include <gtest/gtest.h>
#include <cmath>
#include "SceneFixture.hpp"
#include "core/ClumpMassProperties.hpp"
#include "core/Error.hpp"

using namespace rockfill;
using namespace rockfill::test;

TEST(Clump, MassCentroidInertiaByHand) {
    // Two touching disks of radii 1 and 2 on the x axis, density 3, unit thickness.
    const auto p = clumpMassProperties({Vec2(0.0, 0.0), Vec2(3.0, 0.0)}, {1.0, 2.0}, {3.0, 3.0});
    const double m1 = 3.0 * M_PI, m2 = 12.0 * M_PI;
    EXPECT_NEAR(p.mass, m1 + m2, 1e-12);
    const double xc = 3.0 * m2 / (m1 + m2);  // = 2.4
    EXPECT_NEAR(p.centroid.x, xc, 1e-12);
    EXPECT_NEAR(p.centroid.y, 0.0, 1e-12);
    const double I = 0.5 * m1 * 1.0 + m1 * xc * xc + 0.5 * m2 * 4.0 + m2 * (3.0 - xc) * (3.0 - xc);
    EXPECT_NEAR(p.inertia, I, 1e-9);
}

TEST(Clump, HexRhombusOfFour) {
    // Four touching disks of radius r in a rhombus (hex packing): centroid at the middle,
    // inertia 4*(m r^2/2) + m*(2 * (sqrt3 r)^2 + 2 * r^2).
    const double r = 0.002, s3 = std::sqrt(3.0);
    Scene s;
    const int mat = s.addMaterial(frictMat(2052.0, 1e8, 1e8, 0.5));
    const int b = s.addClump({Vec2(-r, 0), Vec2(r, 0), Vec2(0, s3 * r), Vec2(0, -s3 * r)}, {r, r, r, r}, mat);
    const double m = 2052.0 * M_PI * r * r;
    EXPECT_NEAR(s.bodies.mass[b], 4 * m, 1e-15);
    EXPECT_NEAR(s.bodies.x[b], 0.0, 1e-15);
    EXPECT_NEAR(s.bodies.y[b], 0.0, 1e-15);
    EXPECT_NEAR(s.bodies.inertia[b], 4 * 0.5 * m * r * r + m * (2 * 3 * r * r + 2 * r * r), 1e-18);
}

TEST(Clump, OverlappingMembersRefused) {
    try {
        clumpMassProperties({Vec2(0, 0), Vec2(1.5, 0)}, {1.0, 1.0}, {1.0, 1.0});
        FAIL() << "overlap not detected";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("overlap"), std::string::npos);
    }
}

// A free spinning clump keeps its angular momentum, and its members stay rigid.
TEST(Clump, SpinningClumpKeepsAngularMomentumAndShape) {
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e7, 1e7, 0.5));
    const int b = s.addClump({Vec2(0, 0), Vec2(0.02, 0), Vec2(0.01, 0.0173205080757)}, {0.01, 0.01, 0.0099}, mat);
    s.setBodyVelocity(b, Vec2(0.1, -0.2), 3.0);
    standardEngines(s, 0.0);
    s.setDt(0.5 * s.criticalDt());
    const double L0 = s.bodies.inertia[b] * s.bodies.omega[b];
    const double d01 = std::hypot(s.disks.x[1] - s.disks.x[0], s.disks.y[1] - s.disks.y[0]);
    s.run(10000);
    EXPECT_NEAR(s.bodies.inertia[b] * s.bodies.omega[b], L0, 1e-14 * std::fabs(L0));
    EXPECT_NEAR(std::hypot(s.disks.x[1] - s.disks.x[0], s.disks.y[1] - s.disks.y[0]), d01, 1e-12);
    EXPECT_NEAR(s.bodies.theta[b], 3.0 * s.time, 1e-9);
}

// Members of one clump never form a pair, even when they touch.
TEST(Clump, MembersNeverInteract) {
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e7, 1e7, 0.5));
    s.addClump({Vec2(0, 0), Vec2(0.02, 0)}, {0.01, 0.01}, mat);
    standardEngines(s, 0.0);
    s.setDt(0.5 * s.criticalDt());
    s.run(10);
    EXPECT_EQ(s.contacts.size(), 0u);
}
