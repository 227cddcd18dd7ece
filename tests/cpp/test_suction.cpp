// Suction: Kelvin's law, the default stiffness map, and flooding during a run.
#include <gtest/gtest.h>
#include <cmath>
#include "BondFixture.hpp"
#include "core/Error.hpp"
#include "dem/Suction.hpp"

using namespace rockfill;
using namespace rockfill::test;

TEST(Suction, KelvinAtTwentyDegrees) {
    EXPECT_NEAR(kelvinSuction(0.50, 293.15) / 1e6, 93.6, 0.2);
    EXPECT_NEAR(kelvinSuction(0.75, 293.15) / 1e6, 38.9, 0.2);
    EXPECT_DOUBLE_EQ(kelvinSuction(1.0), 0.0);
    EXPECT_NEAR(relativeHumidityFromSuction(kelvinSuction(0.6, 300.0), 300.0), 0.6, 1e-12);
    EXPECT_THROW(kelvinSuction(0.0), InputError);
    EXPECT_THROW(kelvinSuction(1.01), InputError);
    EXPECT_THROW(kelvinSuction(50.0), InputError);  // percent, not a fraction
}

TEST(Suction, StudyMapReturnsTheStudyValuesAndIsMonotone) {
    const auto m = SuctionStiffnessMap::study();
    EXPECT_DOUBLE_EQ(m(0.0), 1.1e8);
    EXPECT_NEAR(m(kelvinSuction(0.75)), 1.0e8, 1e-6);
    EXPECT_NEAR(m(kelvinSuction(0.50)), 0.95e8, 1e-6);
    double prev = m(0.0);
    for (int i = 1; i <= 200; ++i) {
        const double k = m(kelvinSuction(0.5) * i / 200.0);
        EXPECT_LE(k, prev + 1e-6);  // monotone between the points: no overshoot
        prev = k;
    }
    EXPECT_THROW(m(kelvinSuction(0.4)), InputError);  // beyond the last point: not defined
}

TEST(Suction, BadMapsRefused) {
    EXPECT_THROW(SuctionStiffnessMap::table({0.0, 1e6, 2e6}, {1.0, 2.0, 1.5}), InputError);  // not monotone
    EXPECT_THROW(SuctionStiffnessMap::table({0.0, 1e6, 1e6}, {1.0, 2.0, 3.0}), InputError);  // suctions not increasing
    EXPECT_THROW(SuctionStiffnessMap::table({0.0}, {1.0}), InputError);
    EXPECT_THROW(SuctionStiffnessMap::parametric(1e8, 1e8, -1.0, 1.0), InputError);
    const auto p = SuctionStiffnessMap::parametric(1.1e8, 0.95e8, kelvinSuction(0.5), 1.0);
    EXPECT_DOUBLE_EQ(p(0.0), 1.1e8);
    EXPECT_NEAR(p(kelvinSuction(0.5)), 0.95e8, 1e-6);
}

// Flooding while a bond carries load: the stored force does not jump (incremental law); later
// increments use the new stiffness; the change is logged.
TEST(Suction, FloodingChangesStiffnessWithoutJumpAndIsLogged) {
    BondedPair p(bondedMat(1e8, 1e8, 1e12, 1e12));
    model(p.s).setSuction(p.s, kelvinSuction(0.5));
    model(p.s).setSuctionMap(p.s, SuctionStiffnessMap::study());
    EXPECT_NEAR(p.bond().kn, 0.95e8, 1e-6);
    p.s.setDt(1e-6);
    p.s.setBodyVelocity(p.b, Vec2(1e-3, 0.0), 0.0);
    p.s.run(1000);
    const double f0 = p.bond().fn;
    const double slopeDry = (f0 - 0.0) / 1000.0;
    model(p.s).setSuction(p.s, 0.0);  // flood
    EXPECT_DOUBLE_EQ(p.bond().fn, f0);
    EXPECT_NEAR(p.bond().kn, 1.1e8, 1e-6);
    p.s.run(1000);
    const double slopeWet = (p.bond().fn - f0) / 1000.0;
    EXPECT_NEAR(slopeWet / slopeDry, 1.1 / 0.95, 1e-6);
    ASSERT_EQ(model(p.s).suctionLog.size(), 2u);
    EXPECT_NEAR(model(p.s).suctionLog[1].before, kelvinSuction(0.5), 1e-6);
    EXPECT_EQ(model(p.s).suctionLog[1].after, 0.0);
    EXPECT_EQ(model(p.s).suctionLog[1].iter, 1000);
    EXPECT_NEAR(model(p.s).suctionLog[1].bondKn, 1.1e8, 1e-6);
}
