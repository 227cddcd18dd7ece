#include "Checkpoint.hpp"
#include <memory>
#include <vector>
#include "ArchiveIO.hpp"
#include "EngineRegistry.hpp"
#include "Error.hpp"
#include "Scene.hpp"

namespace rockfill {

namespace {
const ArchiveKind kCheckpoint{{'R', 'F', 'C', 'K', 'P', 'T', '\n', '\x1a'}, Checkpoint::formatVersion, "checkpoint"};

template <class Io, class K>
IfRecord<K, FrictPhys> fields(Io& io, K& p) {
    io.pods(p.kn, p.ks, p.mu);
}

template <class Io, class K>
IfRecord<K, Material> fields(Io& io, K& m) {
    io.pods(m.type, m.density, m.kn, m.ks, m.mu);
    io.pods(m.bond.kn, m.bond.ks, m.bond.tensile, m.bond.shear, m.bond.radiusMultiplier);
}

template <class Io, class K>
IfRecord<K, DiskContact> fields(Io& io, K& k) {
    io.pods(k.a, k.b);
    fields(io, k.phys);
    io.pods(k.fn, k.fs, k.un0, k.normal, k.point, k.force, k.rolling, k.slip, k.touching);
}

template <class Io, class K>
IfRecord<K, WallContact> fields(Io& io, K& k) {
    io.pods(k.wall, k.disk);
    fields(io, k.phys);
    io.pods(k.fn, k.fs, k.un0, k.point, k.force, k.rolling, k.slip, k.touching);
}

template <class Io, class K>
IfRecord<K, Wall> fields(Io& io, K& w) {
    io.pods(w.point, w.normal, w.velocity, w.material, w.force, w.lateral);
}

template <class Io, class K>
IfRecord<K, EnergyTotals> fields(Io& io, K& e) {
    io.pods(e.dampingDissipated, e.frictionDissipated, e.gravityWork, e.wallWork, e.bondBreakage);
}

// Each engine: its class name, dead flag, and the fields its class registered (EngineRegistry.hpp).
void writeEngines(ByteWriter& w, const Scene& s) {
    w.section("engines");
    w.pod(std::uint64_t(s.engines.size()));
    for (const auto& e : s.engines) {
        const std::string name = e->className();
        w.bytes(name);
        w.pod(e->dead);
        // Engines of classes not registered (PyRunner) are recorded by name only: their settings are the caller's.
        if (const EngineClass* c = findEngineClass(name)) {
            if (!c->is(*e)) throw InputError("engine '" + name + "' is not the registered engine of that name: cannot checkpoint it");
            c->write(w, *e);
        }
    }
}

// An engine as read: a fresh object of its class with the saved settings (null for a class not
// registered).
struct EngineRecord {
    std::string name;
    bool dead = false;
    const EngineClass* cls = nullptr;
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
        rec.cls = findEngineClass(rec.name);
        if (rec.cls) {
            rec.engine = rec.cls->make();
            rec.cls->read(r, *rec.engine);
            rec.engine->dead = rec.dead;
        }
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
        if (same && recs[i].engine) same = recs[i].cls->is(*have[i]);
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
    rec.cls->assign(to, *rec.engine);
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

// The model's own state, written by the model (SceneModel.hpp).
void modelState(ByteWriter& w, const Scene& s) { s.model().write(w); }
void modelState(ByteReader& r, Scene& s) { s.model().read(r); }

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
    s.model().checkConsistent(s, r);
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
    modelState(io, s);  // the model's state (bonds, suction, effects)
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
    s.model().rebuildIndices(s);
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
