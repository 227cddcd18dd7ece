// The candidate effects E1-E5, each on its own, against its formula (docs/effects.md).
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include <vector>
#include "BondFixture.hpp"
#include "core/Error.hpp"
#include "dem/Effects.hpp"

using namespace rockfill;
using namespace rockfill::test;

TEST(Effects, AllOffByDefault) {
    EffectParams e;
    EXPECT_FALSE(e.e1() || e.e2() || e.e3() || e.e4() || e.e5());
    EXPECT_DOUBLE_EQ(waterWeakeningFactor(e, 0.0), 1.0);
    EXPECT_DOUBLE_EQ(corrosionDamageRate(e, 0.9, 0.0), 0.0);
    EXPECT_DOUBLE_EQ(weibullStrengthFactor(e, 3, 0.05), 1.0);
}

// E1: a wet bond breaks at (1 - loss) of the dry strength.
TEST(Effects, E1WaterWeakeningLowersTheBreakForce) {
    const double sc = 1e6, kn = 1e9, loss = 0.4;
    BondedPair p(bondedMat(kn, kn, sc, 1e12));
    EffectParams e;
    e.weakeningLoss = loss;
    e.weakeningSuction = 10e6;
    p.s.setEffects(e);
    p.s.setSuction(0.0);
    p.s.setDt(1e-6);
    p.s.setBodyVelocity(p.b, Vec2(1e-4 * sc / (kn * 1e-6), 0.0), 0.0);
    double maxT = 0.0;
    for (int i = 0; i < 100000 && p.bond().intact; ++i) {
        p.s.step();
        if (p.bond().intact) maxT = std::max(maxT, -p.bond().fn);
    }
    EXPECT_NEAR(maxT / (sc * 0.01), 1.0 - loss, 0.005);
    EXPECT_NEAR(waterWeakeningFactor(e, 30e6), 1.0 - loss * std::exp(-3.0), 1e-12);
}

// E2: a bond held at constant stress ratio r fails when D = 1 - r, i.e. at
// t_f = (1 - r) / (A exp(-psi/psi_c) ((r - r_th)/(1 - r_th))^n).
TEST(Effects, E2FailureTimeMatchesTheIntegratedDamageLaw) {
    const double sc = 1e6, kn = 1e9, r = 0.8;
    BondedPair p(bondedMat(kn, kn, sc, 1e12));
    EffectParams e;
    e.corrosionRate = 1e-3;
    e.corrosionExponent = 4.0;
    e.corrosionThreshold = 0.3;
    e.corrosionSuction = 20e6;
    p.s.setEffects(e);
    const double psi = 10e6;
    p.s.setSuction(psi);
    p.s.setDt(1e-6);
    // Open the bond to sigma = r sigma_c, then hold it.
    p.s.setBodyVelocity(p.b, Vec2(r * sc / kn / (2000 * 1e-6), 0.0), 0.0);
    p.s.run(2000);
    p.s.setBodyVelocity(p.b, Vec2(), 0.0);
    p.s.run(1);
    ASSERT_NEAR(p.bond().sigma / sc, r, 1e-6);
    const double x = (r - 0.3) / 0.7;
    const double tf = (1.0 - r) / (1e-3 * std::exp(-psi / 20e6) * std::pow(x, 4.0));
    const double dtLab = tf / 2000.0;
    while (p.bond().intact && p.s.labTime < 2 * tf) {
        p.s.advanceLabTime(dtLab);
        p.s.step();  // mechanical re-equilibration between increments
    }
    ASSERT_FALSE(p.bond().intact);
    EXPECT_NEAR(p.s.breakEvents.back().labTime / tf, 1.0, 0.02);
    EXPECT_GT(p.s.breakEvents.back().damage, 0.19);
    // Below the threshold nothing accumulates.
    EXPECT_DOUBLE_EQ(corrosionDamageRate(e, 0.3, 0.0), 0.0);
}

// E3: W = factor at d = d0 follows Weibull(m, 1) (Kolmogorov-Smirnov at a fixed seed), and the
// size effect is (d/d0)^(-2/m).
TEST(Effects, E3WeibullStrengthsAndSizeEffect) {
    EffectParams e;
    e.weibullModulus = 3.0;
    e.weibullSize = 0.02;
    e.weibullSeed = 12345;
    const int n = 4000;
    std::vector<double> w(n);
    for (int g = 0; g < n; ++g) w[g] = weibullStrengthFactor(e, g, 0.02);
    std::sort(w.begin(), w.end());
    double dmax = 0.0;
    for (int i = 0; i < n; ++i) {
        const double F = 1.0 - std::exp(-std::pow(w[i], 3.0));
        dmax = std::max({dmax, std::fabs(F - double(i) / n), std::fabs(F - double(i + 1) / n)});
    }
    EXPECT_LT(dmax, 1.36 / std::sqrt(double(n)));  // KS at 5 %
    const double ratio = weibullStrengthFactor(e, 7, 0.08) / weibullStrengthFactor(e, 7, 0.02);
    EXPECT_NEAR(ratio, std::pow(4.0, -2.0 / 3.0), 1e-12);
    // Reproducible per (seed, grain), and another seed gives other strengths.
    EXPECT_EQ(weibullStrengthFactor(e, 7, 0.02), weibullStrengthFactor(e, 7, 0.02));
    EffectParams f = e;
    f.weibullSeed = 1;
    EXPECT_NE(weibullStrengthFactor(f, 7, 0.02), weibullStrengthFactor(e, 7, 0.02));
}

// E4: a disk pressed against a lateral wall and sliding along it feels mu_w Fn.
TEST(Effects, E4SideWallFrictionOnLateralWallsOnly) {
    Scene s;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.0));  // frictionless material
    const int wl = s.addWall(Vec2(0, 0), Vec2(1, 0), mat);
    const int wb = s.addWall(Vec2(0, -1), Vec2(0, 1), mat);
    (void)wb;
    s.setWallLateral(wl, true);
    const int d = s.addDisk(Vec2(0.0099, 0.0), 0.01, mat);
    s.setBodyBlocked(d, BlockX | BlockY | BlockRot);
    s.setBodyVelocity(d, Vec2(0.0, 0.1), 0.0);
    EffectParams e;
    e.sideWallFriction = 0.35;
    s.setEffects(e);
    standardEngines(s, 0.0);
    s.setDt(1e-5);
    s.run(50);
    ASSERT_EQ(s.wallContacts.size(), 1u);
    const auto& k = s.wallContacts[0];
    EXPECT_NEAR(k.fn, 0.5e6 * 1e-4, 1e-9);
    EXPECT_NEAR(k.force.y, -0.35 * k.fn, 1e-12);
    // Off: the material's mu (0) applies again.
    s.setEffects(EffectParams());
    s.run(5);
    EXPECT_NEAR(s.wallContacts[0].force.y, 0.0, 1e-12);
}

// E5: a disk rolling without slip on a floor decelerates at (2/3) eta g (I = m r^2 / 2).
TEST(Effects, E5RollingResistanceDeceleration) {
    Scene s;
    const double r = 0.01, g = 9.81, eta = 0.05;
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.9));
    s.addWall(Vec2(0, 0), Vec2(0, 1), mat);
    const int d = s.addDisk(Vec2(0.0, r), r, mat);
    EffectParams e;
    e.rollingCoefficient = eta;
    e.rollingStiffness = 1.0;
    s.setEffects(e);
    auto newton = standardEngines(s, 0.9, Vec2(0.0, -g));
    s.setDt(0.05 * s.criticalDt());
    s.run(20000);  // settle
    newton->damping = 0.0;
    s.bodies.vy[d] = 0.0;
    s.setBodyVelocity(d, Vec2(0.2, 0.0), -0.2 / r);  // rolling without slip
    s.run(2000);
    const double v0 = s.bodies.vx[d], t0 = s.time;
    s.run(10000);
    ASSERT_GT(s.bodies.vx[d], 0.0);
    const double decel = (v0 - s.bodies.vx[d]) / (s.time - t0);
    EXPECT_NEAR(decel / (2.0 / 3.0 * eta * g), 1.0, 0.01);
    // Still rolling, not sliding (up to the elastic shear spring oscillating).
    EXPECT_NEAR(s.bodies.omega[d] * r, -s.bodies.vx[d], 0.02 * s.bodies.vx[d]);
}

// E5 switched off: the rolling moments built up while it was on stop acting at once (they are
// updated only while E5 is on), and switching it on again starts them from zero.
TEST(Effects, E5OffLeavesNoRollingMoment) {
    Scene s;
    const double r = 0.01, overlap = 1e-4, eta = 0.1;
    // Frictionless: the contact forces pass through the centres, so any torque is a rolling moment.
    const int mat = s.addMaterial(frictMat(2000.0, 1e6, 1e6, 0.0));
    s.addWall(Vec2(0, 0), Vec2(0, 1), mat);
    const int a = s.addDisk(Vec2(0.0, r - overlap), r, mat);          // on the floor
    const int b = s.addDisk(Vec2(2 * r - overlap, r - overlap), r, mat);  // on the floor, against a
    for (int d : {a, b}) s.setBodyBlocked(d, BlockX | BlockY | BlockRot);
    EffectParams e;
    e.rollingCoefficient = eta;
    s.setEffects(e);
    standardEngines(s, 0.0);
    s.setDt(1e-5);
    s.setBodyVelocity(a, Vec2(), 1.0);  // a spins (prescribed): both its contacts build a moment
    s.run(300);
    ASSERT_EQ(s.wallContacts.size(), 2u);
    ASSERT_EQ(s.contacts.size(), 1u);
    const double limit = eta * r * s.wallContacts[0].fn;  // the wall contact's moment saturates
    ASSERT_GT(std::fabs(s.bodies.torque[a]), limit);        // wall and disk contact together
    ASSERT_GT(std::fabs(s.bodies.torque[b]), 0.1 * limit);

    s.setEffects(EffectParams());
    for (int d : {a, b}) {
        s.setBodyBlocked(d, BlockX | BlockY);  // free to rotate now
        s.setBodyVelocity(d, Vec2(), 0.0);
    }
    s.run(1000);
    for (int d : {a, b}) {
        EXPECT_NEAR(s.bodies.torque[d], 0.0, 1e-12 * limit);
        EXPECT_NEAR(s.bodies.omega[d], 0.0, 1e-9);
    }
    // On again, at rest: no moment left over from before.
    s.setEffects(e);
    s.run(1);
    for (int d : {a, b}) EXPECT_NEAR(s.bodies.torque[d], 0.0, 1e-12 * limit);
}

TEST(Effects, OutOfRangeParametersRefused) {
    EffectParams e;
    e.weakeningLoss = 1.0;
    EXPECT_THROW(e.validate(), InputError);
    e = EffectParams();
    e.corrosionThreshold = -0.1;
    EXPECT_THROW(e.validate(), InputError);
    e = EffectParams();
    e.weibullModulus = -2;
    EXPECT_THROW(e.validate(), InputError);
    e = EffectParams();
    e.rollingCoefficient = std::nan("");
    EXPECT_THROW(e.validate(), InputError);
}
