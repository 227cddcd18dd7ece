// Critical time step: the analytic value for a simple case, refusal of a dt above it, and the
// stop of a run whose contacts stiffen past the step.
#include <gtest/gtest.h>
#include <cmath>
#include "SceneFixture.hpp"
#include "core/Error.hpp"

using namespace rockfill;
using namespace rockfill::test;

TEST(TimeStep, AnalyticForDiskOnWall) {
    Scene s;
    const double r = 0.01, kn = 1e6, ks = 4e5;
    const int mat = s.addMaterial(frictMat(2000.0, kn, ks, 0.5));
    s.addWall(Vec2(0, 0), Vec2(0, 1), mat);
    s.addDisk(Vec2(0, r), r, mat);
    standardEngines(s, 0.0);
    const double m = 2000.0 * M_PI * r * r, I = 0.5 * m * r * r;
    // One contact: translation sqrt(m / max(kn, ks)), rotation sqrt(I / (ks r^2)).
    const double knc = kn / 2, ksc = ks / 2;
    const double expect = std::min(std::sqrt(m / knc), std::sqrt(I / (ksc * r * r)));
    EXPECT_NEAR(s.criticalDt(), expect, 1e-12 * expect);
}

namespace {
// Two free disks 0.1 mm apart (a potential contact), standard engines; returns the material.
int nearPair(Scene& s) {
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.5));
    s.addDisk(Vec2(0, 0), 0.01, mat);
    s.addDisk(Vec2(0.0201, 0), 0.01, mat);
    standardEngines(s, 0.0);
    return mat;
}
}  // namespace

TEST(TimeStep, DtAboveCriticalRefused) {
    Scene s;
    nearPair(s);
    const double dtc = s.criticalDt();
    EXPECT_NO_THROW(s.setDt(dtc));
    try {
        s.setDt(1.01 * dtc);
        FAIL() << "dt above critical accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("critical"), std::string::npos);
    }
    EXPECT_THROW(s.setDt(-1.0), InputError);
    EXPECT_THROW(s.setDt(std::nan("")), InputError);
}

TEST(TimeStep, RunStopsWhenContactsStiffen) {
    Scene s;
    const int mat = nearPair(s);
    s.setDt(0.9 * s.criticalDt());
    s.run(5);
    s.setMaterial(mat, frictMat(2000.0, 1e8, 1e8, 0.5));  // 100x stiffer: dt now 9x too large
    EXPECT_THROW(s.run(5), SimulationError);
}
