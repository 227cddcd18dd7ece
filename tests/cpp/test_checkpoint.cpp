// Checkpoints: a run saved mid-way, restored into a fresh scene and continued ends bit-identical
// to the run that never stopped; damaged files and other versions are refused, leaving the
// scene as it was.
#include <gtest/gtest.h>
#include <unistd.h>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>
#include "BondFixture.hpp"
#include "core/Checkpoint.hpp"
#include "dem/StabilityGuard.hpp"
#include "protocol/OedometerServo.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
// Rows of two-disk bonded clumps, pairs of clumps forming a grain, in a box whose top and bottom
// walls are servoed; every effect on, the time stepper and the guard in the engine list: as much
// state as a run carries.
void bondedColumn(Scene& s) {
    const double r = 0.004;
    Material m = bondedMat(2e8, 2e8, 6e3, 6e3);
    m.kn = m.ks = 2e6;
    const int mat = s.addMaterial(m);
    const int rows = 6, cols = 6;
    const double W = cols * 4 * r + 0.2 * r, H = rows * 2.05 * r + 0.4 * r;
    for (const auto& [p, n] : {std::pair<Vec2, Vec2>{Vec2(0, 0), Vec2(1, 0)}, {Vec2(W, 0), Vec2(-1, 0)},
                               {Vec2(0, 0), Vec2(0, 1)}, {Vec2(0, H), Vec2(0, -1)}})
        s.addWall(p, n, mat);
    s.setWallLateral(0, true);
    s.setWallLateral(1, true);
    for (int i = 0; i < rows; ++i)
        for (int j = 0; j < cols; ++j) {
            const double x = r + 0.1 * r + 4 * r * j, y = r + 0.2 * r + 2.05 * r * i;
            const int b = s.addClump({Vec2(x, y), Vec2(x + 2 * r, y)}, {r, r}, mat);
            s.setBodyGrain(b, (i * cols + j) / 2);
            s.setBodyVelocity(b, Vec2(0.01 * ((i * 7 + j * 3) % 5 - 2), 0.0), 0.5 * ((i + j) % 3 - 1));
        }
    auto loop = bondedEngines(s);
    auto newton = std::static_pointer_cast<NewtonIntegrator>(s.engines[3]);
    newton->gravity = Vec2(0.0, -9.81);
    auto servo = std::make_shared<OedometerServo>();
    servo->leftWall = 0, servo->rightWall = 1, servo->bottomWall = 2, servo->topWall = 3;
    servo->targetStress = 5e4;
    servo->maxVelocity = 0.05;
    auto stepper = std::make_shared<GlobalStiffnessTimeStepper>();
    stepper->safety = 0.5;
    stepper->interval = 50;
    auto guard = std::make_shared<StabilityGuard>();
    guard->interval = 25;
    s.engines = {s.engines[0], s.engines[1], stepper, loop, servo, newton, guard};
    model(s).bondGrains(s, 0.01);
    model(s).setSuctionMap(s, SuctionStiffnessMap::study());
    model(s).setSuction(s, kelvinSuction(0.5));
    EffectParams e;
    e.weakeningLoss = 0.2;
    e.corrosionRate = 1e-4;
    e.weibullModulus = 3.0;
    e.weibullSeed = 11;
    e.sideWallFriction = 0.3;
    e.rollingCoefficient = 0.1;
    model(s).setEffects(s, e);
    s.trackEnergy = true;
    s.setDt(0.5 * s.criticalDt());
}

std::string scratch(const char* name) { return testing::TempDir() + "/" + std::to_string(getpid()) + "_" + name; }

std::string slurp(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
}

void spit(const std::string& path, const std::string& data) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << data;
}

// Runs f, which must throw InputError with `expect` in its message.
template <class F>
void expectInputError(F f, const std::string& expect) {
    try {
        f();
        ADD_FAILURE() << "no error; expected one with '" << expect << "'";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
}

template <class T>
std::size_t differences(const std::vector<T>& a, const std::vector<T>& b) {
    if (a.size() != b.size()) return std::max(a.size(), b.size());
    std::size_t n = 0;
    for (std::size_t i = 0; i < a.size(); ++i) n += !(a[i] == b[i]);
    return n;
}

// The checked state, field by field (so a failure says what differs), then the whole file.
void expectSameState(const Scene& a, const Scene& b) {
    EXPECT_EQ(a.iter, b.iter);
    EXPECT_EQ(a.dt(), b.dt());
    for (auto v : {&RigidBodyArrays::x, &RigidBodyArrays::y, &RigidBodyArrays::theta, &RigidBodyArrays::vx,
                   &RigidBodyArrays::vy, &RigidBodyArrays::omega, &RigidBodyArrays::fx, &RigidBodyArrays::fy})
        EXPECT_EQ(differences(a.bodies.*v, b.bodies.*v), 0u);
    ASSERT_EQ(a.contacts.size(), b.contacts.size());
    std::vector<double> fa, fb;
    for (std::size_t i = 0; i < a.contacts.size(); ++i) {
        fa.insert(fa.end(), {double(a.contacts[i].a), a.contacts[i].fn, a.contacts[i].fs, a.contacts[i].rolling});
        fb.insert(fb.end(), {double(b.contacts[i].a), b.contacts[i].fn, b.contacts[i].fs, b.contacts[i].rolling});
    }
    EXPECT_EQ(differences(fa, fb), 0u);
    const auto &bondsA = model(a).bonds.list, &bondsB = model(b).bonds.list;
    ASSERT_EQ(bondsA.size(), bondsB.size());
    std::vector<double> ka, kb;
    for (std::size_t i = 0; i < bondsA.size(); ++i) {
        ka.insert(ka.end(), {bondsA[i].fn, bondsA[i].fs, bondsA[i].moment, bondsA[i].damage, double(bondsA[i].intact)});
        kb.insert(kb.end(), {bondsB[i].fn, bondsB[i].fs, bondsB[i].moment, bondsB[i].damage, double(bondsB[i].intact)});
    }
    EXPECT_EQ(differences(ka, kb), 0u);
    EXPECT_EQ(model(a).bonds.breakEvents.size(), model(b).bonds.breakEvents.size());
    EXPECT_EQ(a.energy.dampingDissipated, b.energy.dampingDissipated);
    EXPECT_TRUE(Checkpoint::bytes(a) == Checkpoint::bytes(b)) << "the full checkpoints differ";
}
}  // namespace

TEST(Checkpoint, RestoredRunContinuesBitIdentically) {
    Scene ref;
    bondedColumn(ref);
    ref.run(400);
    const std::string mid = Checkpoint::bytes(ref, "runner state");
    const long rebuildsAtSave = ref.grid.rebuilds;
    model(ref).advanceLabTime(ref, 3600.0);  // E2 damage between runs, as a hold stage does
    ref.run(1500);

    Scene again;
    EXPECT_EQ(Checkpoint::restoreBytes(again, mid, "memory", EngineRestore::Recreate), "runner state");
    EXPECT_EQ(again.iter, 400);
    model(again).advanceLabTime(again, 3600.0);
    again.run(1500);
    expectSameState(ref, again);
    EXPECT_GT(ref.grid.rebuilds, rebuildsAtSave);  // the pair list was rebuilt after the restore
    EXPECT_GT(model(ref).bonds.list.size(), 10u);
    EXPECT_FALSE(model(ref).bonds.breakEvents.empty());  // bonds broke: the event log was exercised
}

TEST(Checkpoint, FileRestoreKeepsTheCallersEngines) {
    Scene ref;
    bondedColumn(ref);
    ref.run(300);
    const std::string path = scratch("ck.rfck");
    Checkpoint::save(ref, path, "x");
    ref.run(700);

    Scene again;
    bondedColumn(again);  // the same set-up, engines included (as the oedometer runner does)
    const auto servo = again.engines[4];
    auto guard = std::static_pointer_cast<StabilityGuard>(again.engines[6]);
    guard->interval = 7;  // overwritten by the file
    Checkpoint::restore(again, path, EngineRestore::MatchExisting);
    EXPECT_EQ(again.engines[4], servo);  // the same objects, the file's settings
    EXPECT_EQ(guard->interval, 25);
    again.run(700);
    expectSameState(ref, again);
    std::remove(path.c_str());
}

TEST(Checkpoint, DamagedFilesAndOtherVersionsAreRefused) {
    Scene s;
    bondedColumn(s);
    s.run(50);
    const std::string good = Checkpoint::bytes(s, "app");
    Scene target;
    bondedColumn(target);
    const std::string before = Checkpoint::bytes(target);
    const std::string path = scratch("bad.rfck");
    auto restore = [&] { Checkpoint::restore(target, path, EngineRestore::MatchExisting); };
    auto refused = [&](const std::string& data, const std::string& expect) {
        spit(path, data);
        expectInputError(restore, expect);
        expectInputError(restore, path);  // names the file
        EXPECT_TRUE(Checkpoint::bytes(target) == before) << "a refused restore changed the scene";
    };
    refused(good.substr(0, good.size() - 100), "truncated");
    refused(good.substr(0, 20), "truncated");
    std::string flipped = good;
    flipped[good.size() / 2] ^= 0x10;
    refused(flipped, "checksum mismatch");
    for (const std::uint32_t v : {Checkpoint::formatVersion - 1, Checkpoint::formatVersion + 1}) {  // older, newer
        std::string other = good;
        other[8] = char(v);  // the format version follows the 8 magic bytes (little-endian)
        refused(other, "format version " + std::to_string(v));
    }
    std::string other = good;
    other[0] = 'X';
    refused(other, "not a rockfill checkpoint");
    refused(good + "tail", "after the announced payload");
    std::remove(path.c_str());
    expectInputError(restore, "no such file");
}

TEST(Checkpoint, OtherEngineListRefused) {
    Scene s;
    bondedColumn(s);
    const std::string good = Checkpoint::bytes(s);
    Scene plain;
    bondedColumn(plain);
    plain.engines.pop_back();  // no guard
    expectInputError([&] { Checkpoint::restoreBytes(plain, good, "f.rfck", EngineRestore::MatchExisting); }, "engine list");
}

TEST(Checkpoint, SaveReplacesTheFileWholeAndLeavesNoTemporary) {
    Scene s;
    bondedColumn(s);
    const std::string dir = scratch("dir");
    ASSERT_EQ(system(("mkdir -p " + dir).c_str()), 0);
    const std::string path = dir + "/ck.rfck";
    Checkpoint::save(s, path);
    s.run(10);
    Checkpoint::save(s, path, "second");
    EXPECT_EQ(slurp(path), Checkpoint::bytes(s, "second"));
    EXPECT_EQ(system(("test $(ls -A " + dir + " | wc -l) -eq 1").c_str()), 0);  // no temporary left
    EXPECT_THROW(Checkpoint::save(s, dir + "/missing/ck.rfck"), InputError);
    EXPECT_EQ(system(("rm -r " + dir).c_str()), 0);
}
