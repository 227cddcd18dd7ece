#include "Checkpoint.hpp"
#include <memory>
#include <type_traits>
#include <vector>
#include "../dem/InteractionLoop.hpp"
#include "../dem/NewtonIntegrator.hpp"
#include "ArchiveIO.hpp"
#include "Engines.hpp"
#include "Error.hpp"
#include "Scene.hpp"
#include "StabilityGuard.hpp"

namespace rockfill {

namespace {
const ArchiveKind kCheckpoint{{'R', 'F', 'C', 'K', 'P', 'T', '\n', '\x1a'}, Checkpoint::formatVersion, "checkpoint"};

// One field list per record type serves the writer (const records) and the reader.
template <class K, class T>
using If = std::enable_if_t<std::is_same_v<std::remove_const_t<K>, T>>;

template <class Io, class K>
If<K, FrictPhys> fields(Io& io, K& p) {
    io.pods(p.kn, p.ks, p.mu);
}

template <class Io, class K>
If<K, Material> fields(Io& io, K& m) {
    io.pods(m.type, m.density, m.kn, m.ks, m.mu);
    io.pods(m.bond.kn, m.bond.ks, m.bond.tensile, m.bond.shear, m.bond.radiusMultiplier);
}

template <class Io, class K>
If<K, DiskContact> fields(Io& io, K& k) {
    io.pods(k.a, k.b);
    fields(io, k.phys);
    io.pods(k.fn, k.fs, k.un0, k.normal, k.point, k.force, k.rolling, k.slip, k.touching);
}

template <class Io, class K>
If<K, WallContact> fields(Io& io, K& k) {
    io.pods(k.wall, k.disk);
    fields(io, k.phys);
    io.pods(k.fn, k.fs, k.un0, k.point, k.force, k.rolling, k.slip, k.touching);
}

template <class Io, class K>
If<K, Wall> fields(Io& io, K& w) {
    io.pods(w.point, w.normal, w.velocity, w.material, w.force, w.lateral);
}

template <class Io, class K>
If<K, ParallelBond> fields(Io& io, K& k) {
    io.pods(k.a, k.b, k.grain, k.radius, k.area, k.inertia, k.kn, k.ks, k.knRatio, k.tensile, k.shear, k.strengthFactor);
    io.pods(k.damage, k.fn, k.fs, k.moment, k.sigma, k.tau, k.point, k.normal, k.force, k.intact, k.brokeNow);
}

template <class Io, class K>
If<K, BondBreakEvent> fields(Io& io, K& e) {
    io.pods(e.iter, e.time, e.labTime, e.stage, e.bond, e.a, e.b, e.grain, e.mode, e.x, e.y, e.sigma, e.tau, e.damage);
}

template <class Io, class K>
If<K, SuctionChange> fields(Io& io, K& c) {
    io.pods(c.iter, c.time, c.labTime, c.stage, c.before, c.after, c.bondKn);
}

template <class Io, class K>
If<K, EffectParams> fields(Io& io, K& e) {
    io.pods(e.weakeningLoss, e.weakeningSuction, e.corrosionRate, e.corrosionExponent, e.corrosionThreshold,
            e.corrosionSuction);
    // E3's generator is counter-based on (seed, grain): the seed is all its state.
    io.pods(e.weibullModulus, e.weibullSize, e.weibullSeed);
    io.pods(e.sideWallFriction, e.rollingCoefficient, e.rollingStiffness);
}

template <class Io, class K>
If<K, SuctionStiffnessMap> fields(Io& io, K& m) {
    io.pod(m.kind);
    io.array(m.psi);
    io.array(m.k);
    io.pods(m.kSat, m.kRef, m.psiRef, m.beta);
}

template <class Io, class K>
If<K, EnergyTotals> fields(Io& io, K& e) {
    io.pods(e.dampingDissipated, e.frictionDissipated, e.gravityWork, e.wallWork, e.bondBreakage);
}

// ---- engines: settings by class (and the guard's history)
template <class Io, class E>
If<E, ForceResetter> engineFields(Io&, E&) {}

template <class Io, class E>
If<E, GridCollider> engineFields(Io& io, E& e) {
    io.pod(e.verletDist);
}

template <class Io, class E>
If<E, GlobalStiffnessTimeStepper> engineFields(Io& io, E& e) {
    io.pods(e.safety, e.interval);
}

template <class Io, class E>
If<E, InteractionLoop> engineFields(Io& io, E& e) {
    for (auto* list : {&e.geomFunctors, &e.physFunctors, &e.lawFunctors}) io.array(*list);
}

template <class Io, class E>
If<E, NewtonIntegrator> engineFields(Io& io, E& e) {
    io.pods(e.damping, e.gravity);
}

template <class Io, class E>
If<E, OedometerServo> engineFields(Io& io, E& e) {
    io.pods(e.topWall, e.bottomWall, e.leftWall, e.rightWall, e.targetStress, e.maxVelocity, e.band, e.deadband,
            e.stepGain, e.active, e.lateral);
}

template <class Io, class E>
If<E, StabilityGuard> engineFields(Io& io, E& e) {
    io.pods(e.interval, e.maxOverlap, e.maxStepFraction, e.dtFactor, e.energyGrowth);
    io.pods(e.history.valid, e.history.iter, e.history.energy, e.history.wallWork, e.history.momentX, e.history.momentY);
}

// Calls f with a null pointer of the core engine class called `name`; false for any other name.
template <class F>
bool withEngineClass(const std::string& name, F&& f) {
    if (name == "ForceResetter") return f(static_cast<ForceResetter*>(nullptr)), true;
    if (name == "GridCollider") return f(static_cast<GridCollider*>(nullptr)), true;
    if (name == "GlobalStiffnessTimeStepper") return f(static_cast<GlobalStiffnessTimeStepper*>(nullptr)), true;
    if (name == "InteractionLoop") return f(static_cast<InteractionLoop*>(nullptr)), true;
    if (name == "NewtonIntegrator") return f(static_cast<NewtonIntegrator*>(nullptr)), true;
    if (name == "OedometerServo") return f(static_cast<OedometerServo*>(nullptr)), true;
    if (name == "StabilityGuard") return f(static_cast<StabilityGuard*>(nullptr)), true;
    return false;
}

template <class Tag>
using EngineOf = std::remove_pointer_t<Tag>;

void writeEngines(ByteWriter& w, const Scene& s) {
    w.section("engines");
    w.pod(std::uint64_t(s.engines.size()));
    for (const auto& e : s.engines) {
        const std::string name = e->className();
        w.bytes(name);
        w.pod(e->dead);
        // Engines outside the core (PyRunner) are recorded by name only: their settings are the caller's.
        withEngineClass(name, [&](auto* tag) {
            const auto* typed = dynamic_cast<const EngineOf<decltype(tag)>*>(e.get());
            if (!typed) throw InputError("engine '" + name + "' is not the core engine of that name: cannot checkpoint it");
            engineFields(w, *typed);
        });
    }
}

// An engine as read: a fresh object of its class with the saved settings (null outside the core).
struct EngineRecord {
    std::string name;
    bool dead = false;
    std::shared_ptr<Engine> engine;
};

std::vector<EngineRecord> readEngines(ByteReader& r) {
    r.section("engines");
    std::uint64_t n = 0;
    r.pod(n);
    if (n > 10000) r.fail(str(n) + " engines: not a plausible engine list");
    std::vector<EngineRecord> recs(n);
    for (auto& rec : recs) {
        r.bytes(rec.name);
        r.pod(rec.dead);
        withEngineClass(rec.name, [&](auto* tag) {
            auto e = std::make_shared<EngineOf<decltype(tag)>>();
            engineFields(r, *e);
            e->dead = rec.dead;
            rec.engine = e;
        });
    }
    return recs;
}

std::string names(const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
    return s + "]";
}

// Throws unless `have` is the same list of classes as `recs`.
void checkSameEngines(const std::vector<std::shared_ptr<Engine>>& have, const std::vector<EngineRecord>& recs,
                      const std::string& source) {
    std::vector<std::string> mine, theirs;
    bool same = have.size() == recs.size();
    for (std::size_t i = 0; i < have.size(); ++i) {
        mine.push_back(have[i]->className());
        if (same && mine[i] != recs[i].name) same = false;
        if (same && recs[i].engine)
            withEngineClass(recs[i].name, [&](auto* tag) { same = dynamic_cast<EngineOf<decltype(tag)>*>(have[i].get()) != nullptr; });
    }
    for (const auto& r : recs) theirs.push_back(r.name);
    if (!same)
        throw InputError("checkpoint " + source + ": its engine list " + names(theirs) + " differs from the scene's " + names(mine) +
                         "; restore into a scene set up with the same engines (or load it as a new scene)");
}

void copyEngine(Engine& to, const EngineRecord& rec) {
    if (!rec.engine) {
        to.dead = rec.dead;
        return;
    }
    withEngineClass(rec.name, [&](auto* tag) {
        using E = EngineOf<decltype(tag)>;
        *dynamic_cast<E*>(&to) = *std::static_pointer_cast<E>(rec.engine);
    });
}

std::vector<std::shared_ptr<Engine>> recreateEngines(const std::vector<EngineRecord>& recs, const std::string& source) {
    std::vector<std::shared_ptr<Engine>> v;
    for (std::size_t i = 0; i < recs.size(); ++i) {
        if (!recs[i].engine)
            throw InputError("checkpoint " + source + ": engine " + str(i) + " is a " + recs[i].name +
                             ", which a checkpoint cannot recreate (its Python side is not saved); restore into a scene "
                             "with the same engine list instead");
        v.push_back(recs[i].engine);
    }
    return v;
}

// Indices and sizes, so that a damaged file cannot make the kernels read out of bounds.
void checkConsistent(const Scene& s, const ByteReader& r) {
    auto bad = [&](const std::string& what) { r.fail("inconsistent state: " + what); };
    const std::size_t nd = s.disks.r.size(), nb = s.bodies.mass.size(), nw = s.walls.size(), nm = s.materials.size();
    const DiskArrays& D = s.disks;
    for (std::size_t n : {D.x.size(), D.y.size(), D.relx.size(), D.rely.size(), D.body.size(), D.material.size()})
        if (n != nd) bad("disk arrays of different lengths");
    const RigidBodyArrays& B = s.bodies;
    for (std::size_t n : {B.x.size(), B.y.size(), B.theta.size(), B.vx.size(), B.vy.size(), B.omega.size(), B.fx.size(),
                          B.fy.size(), B.torque.size(), B.inertia.size(), B.boundRadius.size(), B.firstDisk.size(),
                          B.nDisks.size(), B.grain.size(), B.blocked.size()})
        if (n != nb) bad("body arrays of different lengths");
    for (const auto& m : s.materials)
        if (m.type != MaterialType::FrictMat && m.type != MaterialType::BondedClumpMat) bad("unknown material type");
    auto in = [](long v, std::size_t n) { return v >= 0 && std::size_t(v) < n; };
    for (std::size_t d = 0; d < nd; ++d)
        if (!in(D.body[d], nb) || !in(D.material[d], nm)) bad("disk " + str(d) + ": body or material out of range");
    for (std::size_t b = 0; b < nb; ++b)
        if (B.nDisks[b] < 1 || !in(B.firstDisk[b], nd) || std::size_t(B.firstDisk[b] + B.nDisks[b]) > nd)
            bad("body " + str(b) + ": members out of range");
    for (const auto& w : s.walls)
        if (!in(w.material, nm)) bad("wall material out of range");
    for (const auto& k : s.contacts)
        if (!in(k.a, nd) || !in(k.b, nd)) bad("contact between disks out of range");
    for (const auto& k : s.wallContacts)
        if (!in(k.wall, nw) || !in(k.disk, nd)) bad("wall contact out of range");
    for (const auto& k : s.bonds)
        if (!in(k.a, nd) || !in(k.b, nd)) bad("bond between disks out of range");
    const double f = s.densityScaling();
    if (!(f >= Scene::kMinDensityScaling && f <= Scene::kMaxDensityScaling)) bad("densityScaling = " + str(f) + " out of range");
}
}  // namespace

template <class Io, class SceneT>
void Checkpoint::sceneFields(Io& io, SceneT& s) {
    auto each = [](auto& io_, auto& k) { fields(io_, k); };
    io.section("materials");
    io.records(s.materials, each);
    io.section("disks");
    auto& D = s.disks;
    for (auto* v : {&D.x, &D.y, &D.r, &D.relx, &D.rely}) io.array(*v);
    for (auto* v : {&D.body, &D.material}) io.array(*v);
    io.section("bodies");
    auto& B = s.bodies;
    for (auto* v : {&B.x, &B.y, &B.theta, &B.vx, &B.vy, &B.omega, &B.fx, &B.fy, &B.torque, &B.mass, &B.inertia, &B.boundRadius})
        io.array(*v);
    for (auto* v : {&B.firstDisk, &B.nDisks, &B.grain}) io.array(*v);
    io.array(B.blocked);
    io.section("walls");
    io.records(s.walls, each);
    // The pair lists as they are (order, shear forces, reference overlaps, rolling moments,
    // touching flags), and the positions of the last rebuild, which decide when the next one
    // happens.
    io.section("contacts");
    io.records(s.contacts, each);
    io.records(s.wallContacts, each);
    io.section("collider");
    auto& G = s.grid;
    io.pods(G.verletDist, G.rebuilds, G.margin_, s.physDirty, s.structureDirty);
    for (auto* v : {&G.x0_, &G.y0_, &G.th0_}) io.array(*v);
    io.array(G.wall0_);
    io.section("bonds");
    io.records(s.bonds, each);
    io.records(s.breakEvents, each);
    io.section("suction");
    io.pods(s.suction_, s.hasSuctionMap);
    fields(io, s.suctionMap);
    io.records(s.suctionLog, each);
    io.section("effects");
    fields(io, s.effects);
    io.section("time");
    io.pods(s.time, s.iter, s.dt_, s.autoDtSafety, s.labTime, s.stage);
    io.section("density scaling");
    io.pod(s.densityScaling_);
    io.section("energy");
    io.pod(s.trackEnergy);
    fields(io, s.energy);
}

void Checkpoint::rebuildIndices(Scene& s) {
    // Both are functions of the saved lists alone (contact or bond order), so they come out as
    // they were.
    s.grid.buildBodyIndex(s);
    s.buildBondIndex();
}

std::string Checkpoint::bytes(const Scene& s, const std::string& appData) {
    ByteWriter w;
    sceneFields(w, s);
    writeEngines(w, s);
    w.section("application data");
    w.bytes(appData);
    return frameArchive(kCheckpoint, w.data());
}

void Checkpoint::save(const Scene& s, const std::string& path, const std::string& appData) {
    writeFileAtomically(path, bytes(s, appData));
}

std::string Checkpoint::restore(Scene& s, const std::string& path, EngineRestore engines) {
    return restoreBytes(s, readWholeFile(path, "checkpoint"), path, engines);
}

std::string Checkpoint::restoreBytes(Scene& s, const std::string& file, const std::string& source, EngineRestore mode) {
    const std::string payload = unframeArchive(kCheckpoint, file, source);
    ByteReader in(payload, "checkpoint " + source);
    Scene fresh;
    sceneFields(in, fresh);
    const std::vector<EngineRecord> recs = readEngines(in);
    std::string appData;
    in.section("application data");
    in.bytes(appData);
    in.expectEnd();
    checkConsistent(fresh, in);
    rebuildIndices(fresh);
    // Everything that can fail has been checked; only now does `s` change.
    if (mode == EngineRestore::Recreate) {
        fresh.engines = recreateEngines(recs, source);
    } else {
        checkSameEngines(s.engines, recs, source);
        for (std::size_t i = 0; i < recs.size(); ++i) copyEngine(*s.engines[i], recs[i]);
        fresh.engines = s.engines;
    }
    s = std::move(fresh);
    return appData;
}

}  // namespace rockfill
