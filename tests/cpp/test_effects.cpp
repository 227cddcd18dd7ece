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
    model(p.s).setEffects(p.s, e);
    model(p.s).setSuction(p.s, 0.0);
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

namespace {
// E2 at the suction psi of the failure-time tests; n = 4, r_th = 0.3.
constexpr double kPsi = 10e6;
EffectParams corrosion() {
    EffectParams e;
    e.corrosionRate = 1e-3;
    e.corrosionExponent = 4.0;
    e.corrosionThreshold = 0.3;
    e.corrosionSuction = 20e6;
    return e;
}

// The damage rate written out from docs/effects/E2-stress-corrosion.md (not the engine's kernel).
double rateAt(const EffectParams& e, double r) {
    const double x = std::max(0.0, (r - e.corrosionThreshold) / (1.0 - e.corrosionThreshold));
    return e.corrosionRate * std::exp(-kPsi / e.corrosionSuction) * std::pow(x, e.corrosionExponent);
}

// Failure time at a constant undamaged ratio r0: t_f = int_0^{1-r0} dD / rate(r0 / (1 - D)),
// composite Simpson with 10^5 intervals.
double failureTime(const EffectParams& e, double r0) {
    const int n = 100000;
    const double h = (1.0 - r0) / n;
    double sum = 0.0;
    for (int i = 0; i <= n; ++i) sum += (i == 0 || i == n ? 1.0 : i % 2 ? 4.0 : 2.0) / rateAt(e, r0 / (1.0 - i * h));
    return sum * h / 3.0;
}

// A bonded pair under E2, loaded along `dir` (x: tension, y: shear) to the ratio r of the
// strength that is not huge (sc), then held still.
struct HeldBond : BondedPair {
    HeldBond(Vec2 dir, double r, double sc)
        : BondedPair(bondedMat(1e11, 1e11, dir.x != 0.0 ? sc : 1e12, dir.y != 0.0 ? sc : 1e12)) {
        model(s).setEffects(s, corrosion());
        model(s).setSuction(s, kPsi);
        s.setDt(1e-6);
        s.setBodyVelocity(b, dir * (r * sc / 1e11 / (2000 * 1e-6)), 0.0);
        s.run(2000);
        s.setBodyVelocity(b, Vec2(), 0.0);
        s.run(1);
    }
    // Alternates lab-time increments with mechanical steps (as a hold stage does) until the
    // bond breaks or `until`.
    void hold(double dtLab, double until) {
        while (bond().intact && s.labTime < until) {
            model(s).advanceLabTime(s, dtLab);
            s.step();
        }
    }
    // Holds with increments dtLab: the bond must break in `mode` at t_f, when D = 1 - r0.
    void expectBreak(double tf, double r0, BondBreakMode mode, double dtLab) {
        hold(dtLab, 2 * tf);
        ASSERT_FALSE(bond().intact);
        const BondBreakEvent& ev = model(s).bonds.breakEvents.back();
        EXPECT_EQ(ev.mode, mode);
        EXPECT_NEAR(ev.labTime / tf, 1.0, 0.02);
        EXPECT_NEAR(ev.damage, 1.0 - r0, 1e-9);
    }
};
}  // namespace

// E2: a bond held at a constant stress fails when r = r0 / (1 - D) reaches 1, at the integral
// t_f; the growth accelerates, so t_f is well below the non-accelerating (1 - r0) / rate(r0).
TEST(Effects, E2TensileFailureTimeIsTheAcceleratingIntegral) {
    const double sc = 1e6;
    HeldBond p(Vec2(1, 0), 0.8, sc);
    const double r0 = p.bond().sigma / sc;
    ASSERT_NEAR(r0, 0.8, 1e-6);
    const double tf = failureTime(corrosion(), r0);
    const double tfConstantRatio = (1.0 - r0) / rateAt(corrosion(), r0);
    ASSERT_GT(tfConstantRatio / tf, 1.1);  // the test tells the two laws apart
    p.expectBreak(tf, r0, BrokenTension, tf / 2000.0);
    // Below the threshold nothing accumulates.
    EXPECT_DOUBLE_EQ(corrosionDamageRate(corrosion(), 0.3, 0.0), 0.0);
}

// E2 in shear: tau / tau_eff = r0 gives the same failure time, and the break is logged as shear.
TEST(Effects, E2ShearFailureTimeIsTheSameIntegral) {
    const double sc = 1e6;
    HeldBond p(Vec2(0, 1), 0.8, sc);
    const double r0 = p.bond().tau / sc;
    ASSERT_NEAR(r0, 0.8, 1e-6);
    ASSERT_LT(p.bond().sigma, 1e-3 * sc);  // pure shear: the tensile ratio is negligible
    const double tf = failureTime(corrosion(), r0);
    p.expectBreak(tf, r0, BrokenShear, tf / 2000.0);
}

// E2 with long increments (10 over 2 t_f): the sub-steps inside advanceLabTime follow the
// accelerating growth, and the break is logged at the lab time it happened inside its increment.
TEST(Effects, E2LongLabTimeIncrementsKeepTheFailureTime) {
    const double sc = 1e6;
    HeldBond p(Vec2(1, 0), 0.8, sc);
    const double r0 = p.bond().sigma / sc, tf = failureTime(corrosion(), r0);
    p.expectBreak(tf, r0, BrokenTension, 0.2 * tf);
    EXPECT_LE(p.s.labTime, 1.2 * tf + 1e-9 * tf);  // broke in the increment that holds t_f
}

// E2 damage lowers both strengths in the mechanical law: a bond at D breaks at (1 - D) sigma_c
// in tension, (1 - D) tau_c in shear.
TEST(Effects, E2DamageLowersTensileAndShearStrength) {
    const double sc = 1e6, kn = 1e9, D = 0.3;
    for (const Vec2 dir : {Vec2(1, 0), Vec2(0, 1)}) {
        BondedPair p(bondedMat(kn, kn, sc, sc));
        model(p.s).bonds.list[0].damage = D;
        p.s.setDt(1e-6);
        p.s.setBodyVelocity(p.b, dir * (1e-4 * sc / (kn * 1e-6)), 0.0);
        double peak = 0.0;
        for (int i = 0; i < 100000 && p.bond().intact; ++i) {
            p.s.step();
            if (p.bond().intact) peak = std::max(peak, dir.x != 0.0 ? p.bond().sigma : p.bond().tau);
        }
        ASSERT_FALSE(p.bond().intact);
        EXPECT_EQ(model(p.s).bonds.breakEvents.back().mode, dir.x != 0.0 ? BrokenTension : BrokenShear);
        EXPECT_NEAR(peak / sc, 1.0 - D, 0.005);
    }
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
    model(s).setEffects(s, e);
    standardEngines(s, 0.0);
    s.setDt(1e-5);
    s.run(50);
    ASSERT_EQ(s.wallContacts.size(), 1u);
    const auto& k = s.wallContacts[0];
    EXPECT_NEAR(k.fn, 0.5e6 * 1e-4, 1e-9);
    EXPECT_NEAR(k.force.y, -0.35 * k.fn, 1e-12);
    // Off: the material's mu (0) applies again.
    model(s).setEffects(s, EffectParams());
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
    model(s).setEffects(s, e);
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
    model(s).setEffects(s, e);
    standardEngines(s, 0.0);
    s.setDt(1e-5);
    s.setBodyVelocity(a, Vec2(), 1.0);  // a spins (prescribed): both its contacts build a moment
    s.run(300);
    ASSERT_EQ(s.wallContacts.size(), 2u);
    ASSERT_EQ(s.contacts.size(), 1u);
    const double limit = eta * r * s.wallContacts[0].fn;  // the wall contact's moment saturates
    ASSERT_GT(std::fabs(s.bodies.torque[a]), limit);        // wall and disk contact together
    ASSERT_GT(std::fabs(s.bodies.torque[b]), 0.1 * limit);

    model(s).setEffects(s, EffectParams());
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
    model(s).setEffects(s, e);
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
