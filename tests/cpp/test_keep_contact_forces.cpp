// A stiffness switch that keeps the contact forces: Scene::setMaterial(id, m, true) gives every
// touching pair of the material a reference overlap un0 so that Fn = kn_new (un - un0) equals
// the force of the old stiffness; further motion adds kn_new du. docs/linear-contact.md.
#include <gtest/gtest.h>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>
#include "PackingFixture.hpp"
#include "core/Checkpoint.hpp"
#include "dem/Ip2_FrictMat_FrictMat_FrictPhys.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
double series(double a, double b) { return Ip2_FrictMat_FrictMat_FrictPhys::series(a, b); }

// A disk (fully blocked, so the geometry is set exactly) pressed by overlap u on a floor wall of
// its own material; the wall is moved to change the overlap.
struct DiskOnWall {
    Scene s;
    int diskMat = -1, wallMat = -1, disk = -1;
    static constexpr double r = 0.01, rho = 2000.0, kWall = 4e8;
    DiskOnWall(double kDisk, double u) {
        diskMat = s.addMaterial(frictMat(rho, kDisk, kDisk, 0.5));
        wallMat = s.addMaterial(frictMat(rho, kWall, kWall, 0.5));
        s.addWall(Vec2(0.0, 0.0), Vec2(0.0, 1.0), wallMat);
        disk = s.addDisk(Vec2(0.0, r - u), r, diskMat);
        s.setBodyBlocked(disk, BlockX | BlockY | BlockRot);
        standardEngines(s, 0.0);
        s.setDt(1e-6);
    }
    // The overlap becomes u: the wall is placed at u - (r - y).
    void overlap(double u) { s.setWallPoint(0, Vec2(0.0, u - (r - s.bodies.y[disk]))); }
    const WallContact& contact() const { return s.wallContacts.at(0); }
    double fn() {
        s.step();
        return contact().fn;
    }
    void switchTo(double kDisk, bool keep) { s.setMaterial(diskMat, frictMat(rho, kDisk, kDisk, 0.5), keep); }
};

double rel(double a, double b) { return std::fabs(a - b) / std::max(std::fabs(b), 1e-300); }

// Steps once at disk stiffness k1 and overlap u, switches to k2 keeping the force; checks that
// the force is kept and un0 = u (1 - kp1/kp2) (kp: the pair's series stiffness). Returns un0.
double switchKeepingForce(DiskOnWall& t, double k1, double k2, double u) {
    const double kp1 = series(DiskOnWall::kWall, k1), kp2 = series(DiskOnWall::kWall, k2);
    t.fn();
    t.switchTo(k2, true);
    EXPECT_LT(rel(t.fn(), kp1 * u), 1e-12);
    EXPECT_NEAR(t.contact().un0, u * (1.0 - kp1 / kp2), 1e-18);
    return t.contact().un0;
}
}  // namespace

// (1) The force is unchanged by the switch; a further approach du adds k2 du; without keeping,
//     the force is k2 u (the total law).
TEST(KeepContactForces, DiskOnWallForceKeptThenIncremental) {
    const double k1 = 5e8, k2 = 2e8, u = 1e-5, du = 2e-6;
    const double kp1 = series(DiskOnWall::kWall, k1), kp2 = series(DiskOnWall::kWall, k2);
    for (const bool stepFirst : {true, false}) {  // with a force stored by a step, and before any step
        DiskOnWall t(k1, u);
        if (stepFirst) {
            EXPECT_NEAR(t.fn() / (kp1 * u), 1.0, 1e-12);
        }
        t.switchTo(k2, true);
        EXPECT_LT(rel(t.fn(), kp1 * u), 1e-12) << "stepFirst " << stepFirst;
        EXPECT_EQ(t.contact().phys.kn, kp2);
        EXPECT_NEAR(t.contact().un0, u - kp1 * u / kp2, 1e-18);
        t.overlap(u + du);
        EXPECT_LT(rel(t.fn(), kp1 * u + kp2 * du), 1e-9);
    }
    DiskOnWall old(k1, u);
    old.fn();
    old.switchTo(k2, false);
    EXPECT_LT(rel(old.fn(), kp2 * u), 1e-12);
    EXPECT_EQ(old.contact().un0, 0.0);
}

// (2a) Stiffer (k2 > k1, un0 > 0): unloading, the force reaches 0 at un = un0 > 0; the pair stays
//      touching and force-free until un exceeds un0 again; it separates with un0 reset.
TEST(KeepContactForces, StifferSwitchUnloadsToZeroBeforeSeparation) {
    const double k1 = 2e8, k2 = 5e8, u = 1e-5;
    DiskOnWall t(k1, u);
    const double un0 = switchKeepingForce(t, k1, k2, u);
    ASSERT_GT(un0, 0.0);
    const double f0 = t.contact().fn, kp2 = series(DiskOnWall::kWall, k2);
    for (const double f : {0.9, 0.5, 0.1}) {  // unloading, still loaded
        t.overlap(un0 + f * (u - un0));
        EXPECT_LT(rel(t.fn(), f * f0), 1e-9) << f;
    }
    for (const double f : {0.99, 0.5, 0.01}) {  // 0 < un <= un0: touching, no force, un0 kept
        t.overlap(f * un0);
        EXPECT_EQ(t.fn(), 0.0) << f;
        EXPECT_EQ(t.contact().touching, 1);
        EXPECT_EQ(t.contact().fs, 0.0);
        EXPECT_EQ(t.contact().un0, un0);
    }
    t.overlap(un0 + 1e-6);  // reloaded past un0: Fn = k2 (un - un0)
    EXPECT_LT(rel(t.fn(), kp2 * 1e-6), 1e-6);
    t.overlap(-1e-7);       // separated: history gone
    EXPECT_EQ(t.fn(), 0.0);
    EXPECT_EQ(t.contact().touching, 0);
    EXPECT_EQ(t.contact().un0, 0.0);
    t.overlap(u);           // a new contact follows the total law of its stiffness
    EXPECT_LT(rel(t.fn(), kp2 * u), 1e-12);
}

// (2b) Softer (k2 < k1, un0 < 0): the pair keeps touching across a gap down to -un0, where its
//      force has come down to zero; beyond it the contact is lost and un0 resets. (Dropped at
//      geometric separation instead, a contact switched at a high stress would let go of
//      kilonewtons at once.)
TEST(KeepContactForces, SofterSwitchUnloadsToZeroAcrossTheGap) {
    const double k1 = 5e8, k2 = 2e8, u = 1e-5, kp2 = series(DiskOnWall::kWall, k2);
    DiskOnWall t(k1, u);
    const double un0 = switchKeepingForce(t, k1, k2, u);
    ASSERT_LT(un0, 0.0);
    t.overlap(0.5 * u);
    EXPECT_LT(rel(t.fn(), kp2 * (0.5 * u - un0)), 1e-9);
    for (const double f : {1e-12, -0.5 * -un0, -0.99 * -un0}) {  // at contact, then across the gap
        const double at = f;
        t.overlap(at);
        EXPECT_LT(rel(t.fn(), kp2 * (at - un0)), 1e-6) << at;
        EXPECT_EQ(t.contact().touching, 1) << at;
        EXPECT_EQ(t.contact().un0, un0);
    }
    t.overlap(un0 - 1e-9);  // beyond the reference overlap: lost, un0 resets
    EXPECT_EQ(t.fn(), 0.0);
    EXPECT_EQ(t.contact().touching, 0);
    EXPECT_EQ(t.contact().un0, 0.0);
    t.overlap(u);
    EXPECT_LT(rel(t.fn(), kp2 * u), 1e-12);
}

// Two switches in a row (before any step) compose: the second starts from the first's physics.
TEST(KeepContactForces, SwitchesCompose) {
    const double u = 1e-5;
    DiskOnWall t(5e8, u);
    const double f0 = series(DiskOnWall::kWall, 5e8) * u;
    t.switchTo(2e8, true);
    t.switchTo(1e9, true);
    t.s.setMaterial(t.wallMat, frictMat(DiskOnWall::rho, 1e8, 1e8, 0.5), true);
    EXPECT_LT(rel(t.fn(), f0), 1e-12);
    EXPECT_EQ(t.contact().phys.kn, series(1e8, 1e9));
}

namespace {
// Free disks in a box of walls (their own material), compressed by the top and right walls,
// then held and damped: a few dozen contacts, all walls loaded.
struct Packing {
    Scene s;
    int diskMat = 0, wallMat = -1;
    static constexpr double rho = 2000.0;
    Packing() {
        packingInBox(s, 36, 0.01, 0.0, frictMat(rho, 5e7, 5e7, 0.5), 4);
        wallMat = s.addMaterial(frictMat(rho, 2e8, 2e8, 0.3));
        for (auto& w : s.walls) w.material = wallMat;
        standardEngines(s, 0.7);
        s.setDt(0.3 * s.criticalDt());
        s.setWallVelocity(1, Vec2(-0.05, 0.0));
        s.setWallVelocity(3, Vec2(0.0, -0.05));
        while (s.walls[1].force.x < 2e4 || s.walls[3].force.y < 2e4) {  // the disks push the walls outwards
            s.step();
            if (s.iter > 200000) throw std::runtime_error("the packing did not load its walls");
        }
        s.setWallVelocity(1, Vec2());
        s.setWallVelocity(3, Vec2());
        s.run(2000);
    }
};

Scene copyOf(const Scene& s) {
    Scene c;
    Checkpoint::restoreBytes(c, Checkpoint::bytes(s), "memory", EngineRestore::Recreate);
    return c;
}

void switchBoth(Scene& s, int diskMat, double kd, int wallMat, double kw, bool keep) {
    s.setMaterial(diskMat, frictMat(Packing::rho, kd, kd, 0.5), keep);
    s.setMaterial(wallMat, frictMat(Packing::rho, kw, kw, 0.3), keep);
}

std::map<std::pair<int, int>, double> contactForces(const Scene& s) {
    std::map<std::pair<int, int>, double> f;
    for (const auto& k : s.contacts)
        if (k.touching) f[{k.a, k.b}] = k.fn;
    for (const auto& k : s.wallContacts)
        if (k.touching) f[{-1 - k.wall, k.disk}] = k.fn;
    return f;
}
}  // namespace

// (3) A packing switched from k1 to k2 (disks and walls) with keepContactForces: every contact
//     force and every wall force as in the same packing left at k1, and so its unbalanced force;
//     without keeping, the forces scale by the series-stiffness ratios (disk-disk and wall-disk
//     differently) and the packing is thrown out of equilibrium.
TEST(KeepContactForces, PackingKeepsEveryForce) {
    Packing p;
    const double kd1 = 5e7, kw1 = 2e8;
    for (const auto& [kd2, kw2] : {std::pair<double, double>{2e7, 8e7}, {1e8, 5e8}}) {  // softer, stiffer
        Scene ref = copyOf(p.s), kept = copyOf(p.s), total = copyOf(p.s);
        for (Scene* s : {&ref, &kept, &total})
            for (std::size_t b = 0; b < s->bodies.size(); ++b) s->setBodyVelocity(int(b), Vec2(), 0.0);  // shear: no increment
        switchBoth(kept, p.diskMat, kd2, p.wallMat, kw2, true);
        switchBoth(total, p.diskMat, kd2, p.wallMat, kw2, false);
        for (Scene* s : {&ref, &kept, &total}) s->step();
        const auto fr = contactForces(ref), fk = contactForces(kept), ft = contactForces(total);
        ASSERT_GT(fr.size(), 60u);
        ASSERT_EQ(fk.size(), fr.size());
        ASSERT_EQ(ft.size(), fr.size());
        int walls = 0;
        for (const auto& [key, f] : fr) {
            ASSERT_GT(f, 0.0);
            EXPECT_LT(rel(fk.at(key), f), 1e-9) << key.first << " " << key.second;
            const double ratio = key.first < 0 ? series(kw2, kd2) / series(kw1, kd1) : series(kd2, kd2) / series(kd1, kd1);
            EXPECT_LT(rel(ft.at(key), ratio * f), 1e-9) << key.first << " " << key.second;
            walls += key.first < 0;
        }
        EXPECT_GT(walls, 15);
        for (std::size_t w = 0; w < ref.walls.size(); ++w) {
            ASSERT_GT(norm(ref.walls[w].force), 1e3) << w;
            EXPECT_LT(norm(kept.walls[w].force - ref.walls[w].force) / norm(ref.walls[w].force), 1e-9) << w;
        }
        // The switch step's unbalanced force is the reference's; in the steps after it the two
        // scenes are different systems (the stiffness sets how a residual force moves the
        // disks), so the kept one stays at the reference's level (measured: 1.5e-7 falling to
        // 1.2e-7 over 10 steps, the reference 1.5e-7 to 0.96e-7), while the total law, whose
        // wall and disk contacts scale by different ratios, throws the packing out of equilibrium
        // (unbalanced force 0.17-0.30).
        const double u0 = ref.unbalancedForce();
        ASSERT_GT(u0, 0.0);
        ASSERT_LT(u0, 1e-5);
        EXPECT_LT(rel(kept.unbalancedForce(), u0), 1e-6);
        EXPECT_GT(total.unbalancedForce(), 1e4 * u0);
        for (int i = 0; i < 10; ++i) {
            for (Scene* s : {&ref, &kept, &total}) s->step();
            EXPECT_LT(kept.unbalancedForce(), 2.0 * u0) << "step " << i << " kd2 " << kd2;
            EXPECT_LT(ref.unbalancedForce(), 2.0 * u0);
            EXPECT_GT(total.unbalancedForce(), 1e4 * u0);
        }
    }
}

// un0 survives rebuilds of the pair list (like the shear force) and checkpoints; a restored run
// continues bit-identically.
TEST(KeepContactForces, ReferenceOverlapSurvivesRebuildsAndCheckpoints) {
    Packing p;
    switchBoth(p.s, p.diskMat, 2e7, p.wallMat, 8e7, true);
    p.s.step();
    std::vector<std::pair<std::pair<int, int>, double>> before;
    for (const auto& k : p.s.contacts)
        if (k.touching) before.push_back({{k.a, k.b}, k.un0});
    ASSERT_GT(before.size(), 30u);
    // A small Verlet margin, so that the compression below rebuilds the list often.
    auto collider = std::static_pointer_cast<GridCollider>(p.s.engines[1]);
    collider->verletDist = p.s.grid.verletDist = 2e-6;
    const long rebuilds = p.s.grid.rebuilds;
    p.s.grid.update(p.s, true);
    EXPECT_EQ(p.s.grid.rebuilds, rebuilds + 1);
    std::size_t i = 0, nonzero = 0;
    for (const auto& k : p.s.contacts)
        if (i < before.size() && before[i].first == std::make_pair(k.a, k.b)) {
            EXPECT_EQ(k.un0, before[i].second);
            nonzero += k.un0 != 0.0;
            ++i;
        }
    EXPECT_EQ(i, before.size());
    EXPECT_EQ(nonzero, before.size());

    // Moving again: the top wall compresses and rebuilds happen.
    p.s.setWallVelocity(3, Vec2(0.0, -0.01));
    const std::string mid = Checkpoint::bytes(p.s);
    p.s.run(3000);
    Scene again;
    Checkpoint::restoreBytes(again, mid, "memory", EngineRestore::Recreate);
    again.run(3000);
    EXPECT_GT(p.s.grid.rebuilds, rebuilds + 5);
    long kept = 0;
    for (const auto& k : p.s.contacts) kept += k.touching && k.un0 != 0.0;
    EXPECT_GT(kept, 10);  // un0 still at work in the continued run
    ASSERT_EQ(again.contacts.size(), p.s.contacts.size());
    for (std::size_t c = 0; c < p.s.contacts.size(); ++c) {
        EXPECT_EQ(again.contacts[c].un0, p.s.contacts[c].un0);
        EXPECT_EQ(again.contacts[c].fn, p.s.contacts[c].fn);
    }
    for (std::size_t c = 0; c < p.s.wallContacts.size(); ++c) EXPECT_EQ(again.wallContacts[c].un0, p.s.wallContacts[c].un0);
    for (std::size_t b = 0; b < p.s.bodies.size(); ++b) {
        EXPECT_EQ(again.bodies.x[b], p.s.bodies.x[b]);
        EXPECT_EQ(again.bodies.vy[b], p.s.bodies.vy[b]);
    }
    EXPECT_TRUE(Checkpoint::bytes(again) == Checkpoint::bytes(p.s));
}

// The elastic energy is 0.5 kn (un - un0)^2 = Fn^2 / (2 kn): with the force kept and the
// stiffness k2, it is k1/k2 times the energy before the switch.
TEST(KeepContactForces, ElasticEnergyUsesTheShiftedOverlap) {
    const double k1 = 5e8, k2 = 2e8, u = 1e-5;
    DiskOnWall t(k1, u);
    const double f1 = t.fn();
    const double kp1 = series(DiskOnWall::kWall, k1), kp2 = series(DiskOnWall::kWall, k2);
    EXPECT_LT(rel(t.s.elasticEnergy(), 0.5 * kp1 * u * u), 1e-12);
    t.switchTo(k2, true);
    t.fn();
    const double du = u - t.contact().un0;
    EXPECT_LT(rel(t.s.elasticEnergy(), 0.5 * kp2 * du * du), 1e-12);
    EXPECT_LT(rel(t.s.elasticEnergy(), f1 * f1 / (2.0 * kp2)), 1e-12);
}
