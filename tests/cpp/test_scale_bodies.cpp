// Scene::scaleBodies: every body scaled about its centroid, its density kept: member offsets and
// radii x f, mass x f^2, inertia x f^4 (2D, unit thickness); centroid, orientation and velocity
// unchanged; factors outside [1e-3, 1e3] refused with the scene left as it was.
#include <gtest/gtest.h>
#include <cmath>
#include <string>
#include <vector>
#include "SceneFixture.hpp"
#include "core/ClumpMassProperties.hpp"
#include "core/Error.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
constexpr double kRho = 2000.0;

// A free disk and an asymmetric three-disk clump (its centroid off its first member), the clump
// rotated by 0.7 rad and both moving. Returns (disk body, clump body).
std::pair<int, int> diskAndRotatedClump(Scene& s) {
    const int mat = s.addMaterial(frictMat(kRho, 1e7, 1e7, 0.5));
    const int d = s.addDisk(Vec2(-0.1, 0.05), 0.012, mat);
    const int c = s.addClump({Vec2(0.0, 0.0), Vec2(0.02, 0.0), Vec2(0.01, 0.0173205080757)}, {0.01, 0.01, 0.006}, mat);
    s.bodies.theta[c] = 0.7;
    s.updateMemberPositions(std::size_t(c));
    s.setBodyVelocity(d, Vec2(0.2, -0.1), 1.5);
    s.setBodyVelocity(c, Vec2(-0.3, 0.05), -2.0);
    return {d, c};
}

Vec2 disk(const Scene& s, int i) { return Vec2(s.disks.x[i], s.disks.y[i]); }
}  // namespace

TEST(ScaleBodies, MassInertiaRadiiAndOffsetsScaleAboutTheCentroid) {
    const double f = 1.7;
    Scene s;
    const auto [d, c] = diskAndRotatedClump(s);
    const Scene before = s;
    s.scaleBodies(f);
    for (const int b : {d, c}) {
        EXPECT_NEAR(s.bodies.mass[b], before.bodies.mass[b] * f * f, 1e-14 * s.bodies.mass[b]);
        EXPECT_NEAR(s.bodies.inertia[b], before.bodies.inertia[b] * std::pow(f, 4), 1e-14 * s.bodies.inertia[b]);
        EXPECT_NEAR(s.bodies.boundRadius[b], before.bodies.boundRadius[b] * f, 1e-15);
        EXPECT_EQ(s.bodies.x[b], before.bodies.x[b]);  // the centroid stays
        EXPECT_EQ(s.bodies.y[b], before.bodies.y[b]);
        EXPECT_EQ(s.bodies.theta[b], before.bodies.theta[b]);
        EXPECT_EQ(s.bodies.vx[b], before.bodies.vx[b]);
        EXPECT_EQ(s.bodies.omega[b], before.bodies.omega[b]);
        const Vec2 centroid(s.bodies.x[b], s.bodies.y[b]);
        for (int i = s.bodies.firstDisk[b]; i < s.bodies.firstDisk[b] + s.bodies.nDisks[b]; ++i) {
            EXPECT_NEAR(s.disks.r[i], before.disks.r[i] * f, 1e-15);
            const Vec2 was = disk(before, i) - centroid, now = disk(s, i) - centroid;
            EXPECT_NEAR(now.x, f * was.x, 1e-15) << "disk " << i;  // radially out: the same direction
            EXPECT_NEAR(now.y, f * was.y, 1e-15) << "disk " << i;
            EXPECT_NEAR(s.disks.relx[i], f * before.disks.relx[i], 1e-15);
            EXPECT_NEAR(s.disks.rely[i], f * before.disks.rely[i], 1e-15);
        }
    }
}

// The scaled clump is the clump one would build at the scaled size: same mass, inertia and
// centroid from the mass properties of the scaled members, and it keeps its orientation (the
// members are where the rotated, scaled body puts them, and stay there as it spins on).
TEST(ScaleBodies, RotatedClumpMatchesOneBuiltAtTheScaledSize) {
    const double f = 0.6;
    Scene s;
    const int c = diskAndRotatedClump(s).second;
    const Vec2 centroid(s.bodies.x[c], s.bodies.y[c]);
    std::vector<Vec2> centres;
    std::vector<double> radii;
    for (int i = s.bodies.firstDisk[c]; i < s.bodies.firstDisk[c] + s.bodies.nDisks[c]; ++i) {
        centres.push_back(centroid + (disk(s, i) - centroid) * f);
        radii.push_back(s.disks.r[i] * f);
    }
    const MassProperties want = clumpMassProperties(centres, radii, std::vector<double>(radii.size(), kRho));
    const double theta = s.bodies.theta[c];
    s.scaleBodies(f);
    EXPECT_NEAR(s.bodies.mass[c], want.mass, 1e-14 * want.mass);
    EXPECT_NEAR(s.bodies.inertia[c], want.inertia, 1e-12 * want.inertia);
    EXPECT_NEAR(want.centroid.x, centroid.x, 1e-15);
    EXPECT_NEAR(want.centroid.y, centroid.y, 1e-15);
    EXPECT_EQ(s.bodies.theta[c], theta);
    for (std::size_t k = 0; k < centres.size(); ++k) {
        EXPECT_NEAR(disk(s, s.bodies.firstDisk[c] + int(k)).x, centres[k].x, 1e-15);
        EXPECT_NEAR(disk(s, s.bodies.firstDisk[c] + int(k)).y, centres[k].y, 1e-15);
    }
    // Spun on for a while: still rigid at the scaled size (the body frame was scaled, not only
    // the current member positions).
    standardEngines(s, 0.0);
    s.setDt(0.5 * s.criticalDt());
    s.run(200);
    const int a = s.bodies.firstDisk[c];
    EXPECT_NEAR(norm(disk(s, a + 1) - disk(s, a)), norm(centres[1] - centres[0]), 1e-12);
    EXPECT_NEAR(norm(disk(s, a + 2) - disk(s, a)), norm(centres[2] - centres[0]), 1e-12);
}

// Grown disks that now overlap touch at the next step: the pair list is rebuilt although no body
// moved (two disks 3 r apart, beyond the Verlet margin of r/2, scaled by 1.6: overlap 0.2 r).
TEST(ScaleBodies, GrownDisksTouchAtTheNextStep) {
    const double r = 0.01;
    Scene s;
    const int mat = s.addMaterial(frictMat(kRho, 1e7, 1e7, 0.5));
    s.addDisk(Vec2(0.0, 0.0), r, mat);
    s.addDisk(Vec2(3.0 * r, 0.0), r, mat);
    standardEngines(s, 0.0);
    s.setDt(0.5 * s.criticalDt());
    s.run(1);
    int touching = 0;
    for (const auto& k : s.contacts) touching += k.touching;
    ASSERT_EQ(touching, 0);
    s.scaleBodies(1.6);
    s.setDt(0.1 * s.criticalDt());
    s.run(1);
    touching = 0;
    double fn = 0.0;
    for (const auto& k : s.contacts) touching += k.touching, fn = std::max(fn, k.fn);
    EXPECT_EQ(touching, 1);
    EXPECT_NEAR(fn, 0.5e7 * 0.2 * r, 0.01 * 0.5e7 * 0.2 * r);  // kn in series x overlap
}

TEST(ScaleBodies, BadFactorRefusedAndSceneUnchanged) {
    Scene s;
    diskAndRotatedClump(s);
    const std::vector<double> mass = s.bodies.mass, r = s.disks.r, relx = s.disks.relx;
    for (const double f : {0.0, -1.0, 1e-4, 2e3, std::nan(""), HUGE_VAL}) {
        try {
            s.scaleBodies(f);
            ADD_FAILURE() << "factor " << f << " accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("scale factor"), std::string::npos) << e.what();
        }
        EXPECT_EQ(s.bodies.mass, mass);
        EXPECT_EQ(s.disks.r, r);
        EXPECT_EQ(s.disks.relx, relx);
    }
    EXPECT_NO_THROW(s.scaleBodies(1e-3));
    EXPECT_NO_THROW(s.scaleBodies(1e3));
}
