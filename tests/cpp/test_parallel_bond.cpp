// The parallel bond against analytic results (docs/parallel-bond.md): breakage in tension at sigma_c A and in
// shear at tau_c A, bending stiffness kn I, the moment term in the peak stress, survival just
// below the strengths, bonding only within grains, and fragments.
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include "BondFixture.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
// R = 0.5 r, A = 2 R, I = 2/3 R^3 for the fixture's r = 0.01.
constexpr double kR = 0.005, kA = 0.01, kI = 2.0 / 3.0 * kR * kR * kR;

// Steps until the bond breaks (at most 200000 steps); returns the largest value() while it held.
template <class Quantity>
double peakWhileIntact(BondedPair& p, Quantity value) {
    double peak = 0.0;
    for (int i = 0; i < 200000 && p.bond().intact; ++i) {
        p.s.step();
        if (p.bond().intact) peak = std::max(peak, value());
    }
    return peak;
}
}  // namespace

TEST(ParallelBond, GeometryFromRadiusMultiplier) {
    BondedPair p(bondedMat(1e8, 1e8, 1e6, 1e6));
    ASSERT_EQ(model(p.s).bonds.list.size(), 1u);
    EXPECT_DOUBLE_EQ(p.bond().radius, kR);
    EXPECT_DOUBLE_EQ(p.bond().area, kA);
    EXPECT_NEAR(p.bond().inertia, kI, 1e-20);
}

TEST(ParallelBond, BreaksInTensionAtSigmaCTimesArea) {
    const double sc = 2e6, kn = 1e9;
    BondedPair p(bondedMat(kn, kn, sc, 1e12));
    p.s.setDt(1e-6);  // both bodies have prescribed motion: dt only sets the increment
    // Pull b along +x; force grows by kn A v dt per step: keep that under 1e-4 of the strength.
    const double v = 1e-4 * sc / (kn * p.s.dt());
    p.s.setBodyVelocity(p.b, Vec2(v, 0.0), 0.0);
    const double maxTension = peakWhileIntact(p, [&] { return -p.bond().fn; });
    ASSERT_FALSE(p.bond().intact);
    ASSERT_EQ(model(p.s).bonds.breakEvents.size(), 1u);
    EXPECT_EQ(model(p.s).bonds.breakEvents[0].mode, BrokenTension);
    EXPECT_NEAR(maxTension / (sc * kA), 1.0, 0.005);
    EXPECT_NEAR(model(p.s).bonds.breakEvents[0].sigma / sc, 1.0, 0.005);
    // After the break the pair is free: no force on b.
    p.s.step();
    EXPECT_DOUBLE_EQ(p.s.bodies.fx[p.b], 0.0);
}

TEST(ParallelBond, BreaksInShearAtTauCTimesArea) {
    const double tc = 1e6, ks = 1e9;
    BondedPair p(bondedMat(1e9, ks, 1e12, tc));
    p.s.setDt(1e-6);  // both bodies have prescribed motion: dt only sets the increment
    const double v = 1e-4 * tc / (ks * p.s.dt());
    p.s.setBodyVelocity(p.b, Vec2(0.0, v), 0.0);
    const double maxShear = peakWhileIntact(p, [&] { return std::fabs(p.bond().fs); });
    ASSERT_EQ(model(p.s).bonds.breakEvents.size(), 1u);
    EXPECT_EQ(model(p.s).bonds.breakEvents[0].mode, BrokenShear);
    EXPECT_NEAR(maxShear / (tc * kA), 1.0, 0.005);
}

TEST(ParallelBond, BendingStiffnessIsKnTimesI) {
    const double kn = 1e9;
    BondedPair p(bondedMat(kn, kn, 1e12, 1e12));
    p.s.setDt(1e-6);  // both bodies have prescribed motion: dt only sets the increment
    const double w = 0.01;
    p.s.setBodyVelocity(p.b, Vec2(), w);
    p.s.run(1000);
    const double theta = p.s.bodies.theta[p.b] - p.s.bodies.theta[p.a];
    // The moment acts on b against the relative rotation.
    EXPECT_NEAR(-p.bond().moment / theta / (kn * kI), 1.0, 0.005);
    // ... and reaches b as a torque (its shear force adds r x Fs, here -r Fs).
    p.s.run(1);
    const double torqueExpected = p.bond().moment + (p.bond().point.x - p.s.bodies.x[p.b]) * p.bond().force.y;
    EXPECT_NEAR(p.s.bodies.torque[p.b], torqueExpected, 1e-9 * std::fabs(torqueExpected));
}

TEST(ParallelBond, PureBendingBreaksAtSigmaCIOverR) {
    const double sc = 1e6, kn = 1e9;
    BondedPair p(bondedMat(kn, kn, sc, 1e12));
    p.s.setDt(1e-6);  // both bodies have prescribed motion: dt only sets the increment
    const double mBreak = sc * kI / kR;
    const double w = 1e-4 * mBreak / (kn * kI * p.s.dt());  // moment step 1e-4 of the break moment
    p.s.setBodyVelocity(p.b, Vec2(), w);
    const double maxMoment = peakWhileIntact(p, [&] { return std::fabs(p.bond().moment); });
    ASSERT_EQ(model(p.s).bonds.breakEvents.size(), 1u);
    EXPECT_EQ(model(p.s).bonds.breakEvents[0].mode, BrokenTension);
    // Normal force stays ~0 under pure rotation about b's centre, so the moment term alone breaks it.
    EXPECT_NEAR(maxMoment / mBreak, 1.0, 0.005);
}

TEST(ParallelBond, SurvivesJustBelowStrengthFor1e5Steps) {
    const double sc = 1e6, tc = 1e6, kn = 1e9;
    BondedPair p(bondedMat(kn, kn, sc, tc));
    p.s.setDt(1e-6);  // both bodies have prescribed motion: dt only sets the increment
    // Open the bond to 99 % of its tensile strength in 1000 steps, then hold.
    const double target = 0.99 * sc * kA / (kn * kA);
    p.s.setBodyVelocity(p.b, Vec2(target / (1000 * p.s.dt()), 0.0), 0.0);
    p.s.run(1000);
    p.s.setBodyVelocity(p.b, Vec2(), 0.0);
    p.s.run(100000);
    EXPECT_TRUE(p.bond().intact);
    EXPECT_NEAR(p.bond().sigma / sc, 0.99, 1e-3);
}

// Two grains of two clumps each, in a row; the grains touch each other, and each clump has
// two touching members. By hand: one bond per grain (between its two clumps), none across.
TEST(ParallelBond, BondsOnlyBetweenClumpsOfOneGrain) {
    Scene s;
    const int mat = s.addMaterial(bondedMat(1e8, 1e8, 1e6, 1e6));
    const double r = 0.01;
    int body = 0;
    for (int c = 0; c < 4; ++c) {
        const double x0 = c * 4 * r;
        body = s.addClump({Vec2(x0, 0), Vec2(x0 + 2 * r, 0)}, {r, r}, mat);
        s.setBodyGrain(body, c / 2);
    }
    bondedEngines(s);
    EXPECT_EQ(model(s).bondGrains(s, 0.01), 2);
    ASSERT_EQ(model(s).bonds.list.size(), 2u);
    for (const auto& k : model(s).bonds.list) {
        EXPECT_NE(s.disks.body[k.a], s.disks.body[k.b]);
        EXPECT_EQ(s.bodies.grain[s.disks.body[k.a]], s.bodies.grain[s.disks.body[k.b]]);
    }
    EXPECT_EQ(model(s).bondGrains(s, 0.01), 0);  // no duplicates
}

TEST(ParallelBond, BreakingEveryBondGivesOneFragmentPerClump) {
    Scene s;
    const int mat = s.addMaterial(bondedMat(1e8, 1e8, 1e6, 1e6));
    const double r = 0.01, h = std::sqrt(3.0) * r;
    // One grain of 6 single-disk clumps on a triangular patch (9 touching pairs).
    const Vec2 c[6] = {{0, 0}, {2 * r, 0}, {4 * r, 0}, {r, h}, {3 * r, h}, {2 * r, 2 * h}};
    for (const auto& p : c) s.setBodyGrain(s.addDisk(p, r, mat), 0);
    bondedEngines(s);
    EXPECT_EQ(model(s).bondGrains(s, 0.01), 9);
    auto labels = model(s).bonds.fragmentLabels(s);
    EXPECT_EQ(*std::max_element(labels.begin(), labels.end()), 0);  // one fragment
    for (auto& k : model(s).bonds.list) k.intact = 0;
    labels = model(s).bonds.fragmentLabels(s);
    EXPECT_EQ(*std::max_element(labels.begin(), labels.end()), 5);  // six fragments
}
