#include "BondedClumpModel.hpp"
#include <algorithm>
#include <cmath>
#include <string>
#include "../core/ArchiveIO.hpp"
#include "../core/Error.hpp"
#include "../core/Scene.hpp"
#include "Ig2_Disk_Disk_ScGeom2D.hpp"
#include "Ig2_Wall_Disk_ScGeom2D.hpp"
#include "Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys.hpp"
#include "Ip2_FrictMat_FrictMat_FrictPhys.hpp"
#include "Law2_ScGeom2D_FrictPhys_CundallStrack.hpp"

namespace rockfill {

namespace {
const bool registered = setSceneModelFactory([]() -> std::unique_ptr<SceneModel> { return std::make_unique<BondedClumpModel>(); });

// The reference overlap that keeps a contact's normal force when its physics goes from `before`
// to `after`: the force now, from the geometry (un, touching) and the old physics, is carried by
// the new stiffness. A pair not touching carries nothing (un0 = 0); a touching one already
// force-free (un <= un0) keeps its un0, so it stays force-free over the same range of overlap.
double rebasedUn0(bool touching, double un, double un0, const FrictPhys& before, const FrictPhys& after) {
    if (!touching) return 0.0;
    const double fn = Law2_ScGeom2D_FrictPhys_CundallStrack::normalForce(before, un, un0);
    return fn > 0.0 ? un - fn / after.kn : un0;
}

// ---- checkpoint field lists (one per record type, for the writer and the reader)
template <class Io, class K>
IfRecord<K, ParallelBond> fields(Io& io, K& k) {
    io.pods(k.a, k.b, k.grain, k.radius, k.area, k.inertia, k.kn, k.ks, k.knRatio, k.tensile, k.shear, k.strengthFactor);
    io.pods(k.damage, k.fn, k.fs, k.moment, k.sigma, k.tau, k.point, k.normal, k.force, k.intact, k.brokeNow);
}

template <class Io, class K>
IfRecord<K, BondBreakEvent> fields(Io& io, K& e) {
    io.pods(e.iter, e.time, e.labTime, e.stage, e.bond, e.a, e.b, e.grain, e.mode, e.x, e.y, e.sigma, e.tau, e.damage);
}

template <class Io, class K>
IfRecord<K, SuctionChange> fields(Io& io, K& c) {
    io.pods(c.iter, c.time, c.labTime, c.stage, c.before, c.after, c.bondKn);
}

template <class Io, class K>
IfRecord<K, EffectParams> fields(Io& io, K& e) {
    io.pods(e.weakeningLoss, e.weakeningSuction, e.corrosionRate, e.corrosionExponent, e.corrosionThreshold,
            e.corrosionSuction);
    // E3's generator is counter-based on (seed, grain): the seed is all its state.
    io.pods(e.weibullModulus, e.weibullSize, e.weibullSeed);
    io.pods(e.sideWallFriction, e.rollingCoefficient, e.rollingStiffness);
}

template <class Io, class K>
IfRecord<K, SuctionStiffnessMap> fields(Io& io, K& m) {
    io.pod(m.kind);
    io.array(m.psi);
    io.array(m.k);
    io.pods(m.kSat, m.kRef, m.psiRef, m.beta);
}
}  // namespace

BondedClumpModel& BondedClumpModel::of(Scene& s) {
    return const_cast<BondedClumpModel&>(of(static_cast<const Scene&>(s)));
}

const BondedClumpModel& BondedClumpModel::of(const Scene& s) {
    const auto* m = dynamic_cast<const BondedClumpModel*>(&s.model());
    if (!m) throw SimulationError("the scene's model is not the bonded-clump model");
    return *m;
}

// ---------------------------------------------------------------- bonds
ParallelBond BondedClumpModel::makeBond(const Scene& s, int a, int b, double kMap) const {
    const auto& D = s.disks;
    ParallelBond k = Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys::makeBond(s.materials[D.material[a]],
                                                                                 s.materials[D.material[b]], D.r[a], D.r[b]);
    k.a = a;
    k.b = b;
    k.grain = s.bodies.grain[D.body[a]];
    if (hasSuctionMap) {
        k.kn = kMap;
        k.ks = kMap * k.knRatio;
    }
    return k;
}

void BondedClumpModel::addedBonds(Scene& s) {
    bonds.setStrengthFactors(s, effects);
    bonds.buildIndex(s);
    s.physDirty = true;  // the time step is checked again before the next step
}

int BondedClumpModel::bondGrains(Scene& s, double tolerance) {
    requireNonNegative("bonding tolerance", tolerance);
    s.grid.update(s, true);
    const auto& D = s.disks;
    double rmax = 0.0;
    for (double r : D.r) rmax = std::max(rmax, r);
    if (tolerance * rmax > s.grid.margin(s))
        throw InputError("bonding tolerance = " + str(tolerance) + ": tolerance * r_max = " + str(tolerance * rmax) +
                         " m exceeds the collider's Verlet margin " + str(s.grid.margin(s)) +
                         " m; raise GridCollider.verletDist or lower the tolerance");
    const std::vector<std::uint64_t> existing = bonds.keys();
    const double kMap = hasSuctionMap ? suctionMap(suction_) : 0.0;
    int made = 0;
    for (const auto& c : s.contacts) {
        const int g = s.bodies.grain[D.body[c.a]];
        if (g < 0 || s.bodies.grain[D.body[c.b]] != g) continue;  // bonds never cross grains
        if (s.materials[D.material[c.a]].type != MaterialType::BondedClumpMat ||
            s.materials[D.material[c.b]].type != MaterialType::BondedClumpMat)
            continue;
        const double gap = std::hypot(D.x[c.b] - D.x[c.a], D.y[c.b] - D.y[c.a]) - D.r[c.a] - D.r[c.b];
        if (gap > tolerance * std::min(D.r[c.a], D.r[c.b])) continue;
        if (std::binary_search(existing.begin(), existing.end(), BondSet::key(c.a, c.b))) continue;
        bonds.list.push_back(makeBond(s, c.a, c.b, kMap));
        ++made;
    }
    addedBonds(s);
    return made;
}

int BondedClumpModel::addBond(Scene& s, int da, int db) {
    addBonds(s, {{da, db}});
    return int(bonds.size()) - 1;
}

void BondedClumpModel::addBonds(Scene& s, const std::vector<std::pair<int, int>>& pairs) {
    const auto& D = s.disks;
    std::vector<std::uint64_t> keys = bonds.keys();
    const double kMap = hasSuctionMap ? suctionMap(suction_) : 0.0;
    std::vector<ParallelBond> fresh;
    for (const auto& [da, db] : pairs) {
        for (int d : {da, db})
            if (d < 0 || d >= int(D.size()))
                throw IndexError("disk id = " + str(d) + ": no such disk; valid ids are 0.." + str(int(D.size()) - 1));
        if (D.body[da] == D.body[db])
            throw InputError("bond between disks " + str(da) + " and " + str(db) + ": both belong to body " + str(D.body[da]) +
                             "; members of one clump are never bonded");
        const Material& ma = s.materials[D.material[da]];
        const Material& mb = s.materials[D.material[db]];
        if (ma.type != MaterialType::BondedClumpMat || mb.type != MaterialType::BondedClumpMat)
            throw InputError("bond between disks " + str(da) + " and " + str(db) + ": both need a BondedClumpMat material (got " +
                             materialTypeName(ma.type) + ", " + materialTypeName(mb.type) + ")");
        const int a = std::min(da, db), b = std::max(da, db);
        const std::uint64_t key = BondSet::key(a, b);
        const auto it = std::lower_bound(keys.begin(), keys.end(), key);
        if (it != keys.end() && *it == key)
            throw InputError("bond between disks " + str(a) + " and " + str(b) + ": already exists");
        keys.insert(it, key);
        fresh.push_back(makeBond(s, a, b, kMap));
    }
    // All pairs valid: only now does the scene change.
    bonds.list.insert(bonds.list.end(), fresh.begin(), fresh.end());
    addedBonds(s);
}

void BondedClumpModel::setBondProperties(Scene& s, double kn, double ks, double tensile, double shear) {
    for (const auto& [name, v] : {std::pair<const char*, double>{"bond kn", kn}, {"bond ks", ks},
                                  {"bond tensile strength", tensile}, {"bond shear strength", shear}})
        if (!std::isfinite(v) || (v <= 0.0 && v != -1.0))
            throw InputError(std::string(name) + " = " + str(v) + ": must be > 0 (or -1 to leave it unchanged)");
    if (hasSuctionMap && (kn > 0.0 || ks > 0.0))
        throw InputError("bond kn = " + str(kn) + ", ks = " + str(ks) +
                         ": bond stiffness is set by the suction map while one is active; clear it first");
    for (auto& k : bonds.list) {
        if (kn > 0.0) k.kn = kn;
        if (ks > 0.0) k.ks = ks;
        if (kn > 0.0 || ks > 0.0) k.knRatio = k.ks / k.kn;
        if (tensile > 0.0) k.tensile = tensile;
        if (shear > 0.0) k.shear = shear;
    }
    s.physDirty = true;
}

// ---------------------------------------------------------------- suction
namespace {
void setBondStiffness(std::vector<ParallelBond>& bonds, double k) {
    for (auto& b : bonds) {
        b.kn = k;
        b.ks = k * b.knRatio;
    }
}
}  // namespace

void BondedClumpModel::setSuctionMap(Scene& s, const SuctionStiffnessMap& m) {
    m.validate();
    const double k = m(suction_);  // must be defined at the current suction
    suctionMap = m;
    hasSuctionMap = true;
    setBondStiffness(bonds.list, k);
    s.physDirty = true;
}

void BondedClumpModel::setSuction(Scene& s, double psi) {
    requireNonNegative("suction [Pa]", psi);
    const double k = hasSuctionMap ? suctionMap(psi) : 0.0;  // throws before anything changes
    SuctionChange c{s.iter, s.time, s.labTime, s.stage, suction_, psi, k};
    suction_ = psi;
    if (hasSuctionMap) {
        setBondStiffness(bonds.list, k);
        s.physDirty = true;
    }
    suctionLog.push_back(c);
}

// ---------------------------------------------------------------- effects
void BondedClumpModel::setEffects(Scene& s, const EffectParams& e) {
    e.validate();
    const bool e3Changed = e.weibullModulus != effects.weibullModulus || e.weibullSize != effects.weibullSize ||
                           e.weibullSeed != effects.weibullSeed;
    const bool e4Changed = e.sideWallFriction != effects.sideWallFriction;
    effects = e;
    if (e3Changed) bonds.setStrengthFactors(s, effects);
    if (e4Changed || e.e5()) s.physDirty = true;
    // The contact loop updates the stored rolling moments only while E5 is on, and the body sums
    // always add them: with E5 off they must be zero, so nothing acts, and E5 switched on again
    // starts from fresh moments.
    if (!e.e5()) {
        for (auto& k : s.contacts) k.rolling = 0.0;
        for (auto& k : s.wallContacts) k.rolling = 0.0;
    }
}

int BondedClumpModel::advanceLabTime(Scene& s, double dtLab) {
    requirePositive("lab time increment [s]", dtLab);
    std::vector<std::pair<double, int>> broken;  // (lab time into the increment, bond)
    if (effects.e2()) {
        const double f1 = waterWeakeningFactor(effects, suction_);
        for (std::size_t i = 0; i < bonds.size(); ++i) {
            ParallelBond& k = bonds.list[i];
            if (!k.intact) continue;
            const double u = bondStrengthFactor(k, f1);
            const double rt = k.sigma / (k.tensile * u), rs = k.tau / (k.shear * u), r0 = std::max(rt, rs);
            const double before = k.damage;
            const CorrosionOutcome c = corrodeBond(effects, r0, suction_, before, dtLab);
            k.damage = c.damage;
            if (c.failedAfter < 0.0) continue;
            // Tension if its criterion is met at failure, checked first as in the mechanical law:
            // sigma >= (1 - D) sigma_eff with D = max(before, 1 - r0).
            k.intact = 0;
            k.brokeNow = rt >= std::min(1.0 - before, r0) ? BrokenTension : BrokenShear;
            broken.emplace_back(c.failedAfter, int(i));
        }
    }
    std::sort(broken.begin(), broken.end());  // the log in lab-time order (bond order at equal times)
    for (const auto& [after, i] : broken) bonds.recordBreak(s, std::size_t(i), s.labTime + after);
    s.labTime += dtLab;
    return int(broken.size());
}

// ---------------------------------------------------------------- contact physics
// Both material types make the same frictional contact physics (BondedClumpMat's contact part
// is a FrictMat); E4 replaces the friction of contacts with lateral walls.
FrictPhys BondedClumpModel::diskPairPhys(const Scene& s, int a, int b) const {
    return Ip2_FrictMat_FrictMat_FrictPhys::go(s.materials[s.disks.material[a]], s.materials[s.disks.material[b]]);
}

FrictPhys BondedClumpModel::wallPairPhys(const Scene& s, int w, int d) const {
    FrictPhys p = Ip2_FrictMat_FrictMat_FrictPhys::go(s.materials[s.walls[w].material], s.materials[s.disks.material[d]]);
    if (effects.e4() && s.walls[w].lateral) p.mu = effects.sideWallFriction;
    return p;
}

FrictPhys BondedClumpModel::materialPairPhys(const Material& a, const Material& b) const {
    return Ip2_FrictMat_FrictMat_FrictPhys::go(a, b);
}

void BondedClumpModel::keepContactForces(Scene& s, int id) const {
    const auto& D = s.disks;
    for (auto& k : s.contacts) {
        if (D.material[k.a] != id && D.material[k.b] != id) continue;
        ScGeom2D g;
        const bool touching =
            Ig2_Disk_Disk_ScGeom2D::go(Vec2(D.x[k.a], D.y[k.a]), D.r[k.a], Vec2(D.x[k.b], D.y[k.b]), D.r[k.b], g);
        k.un0 = rebasedUn0(touching, touching ? g.penetration : 0.0, k.un0, k.phys, diskPairPhys(s, k.a, k.b));
    }
    for (auto& k : s.wallContacts) {
        const Wall& w = s.walls[k.wall];
        if (w.material != id && D.material[k.disk] != id) continue;
        ScGeom2D g;
        const bool touching = Ig2_Wall_Disk_ScGeom2D::go(w.point, w.normal, Vec2(D.x[k.disk], D.y[k.disk]), D.r[k.disk], g);
        k.un0 = rebasedUn0(touching, touching ? g.penetration : 0.0, k.un0, k.phys, wallPairPhys(s, k.wall, k.disk));
    }
}

double BondedClumpModel::contactRollingStiffness() const { return effects.e5() ? effects.rollingStiffness : 0.0; }

void BondedClumpModel::addStiffness(const Scene& s, BodyStiffness& k) const { bonds.addStiffness(s, k); }

void BondedClumpModel::addForceMagnitudes(double& sum, long& count) const { bonds.addForceMagnitudes(sum, count); }

double BondedClumpModel::elasticEnergy(const Scene& s) const {
    double e = bonds.elasticEnergy();
    for (const auto& k : s.contacts)
        if (k.touching) e += Law2_ScGeom2D_FrictPhys_CundallStrack::elasticEnergy(k.phys, k.fn, k.fs);
    for (const auto& k : s.wallContacts)
        if (k.touching) e += Law2_ScGeom2D_FrictPhys_CundallStrack::elasticEnergy(k.phys, k.fn, k.fs);
    return e;
}

// ---------------------------------------------------------------- checkpoints
template <class Io, class Model>
void BondedClumpModel::stateFields(Io& io, Model& m) {
    auto each = [](auto& io_, auto& k) { fields(io_, k); };
    io.section("bonds");
    io.records(m.bonds.list, each);
    io.records(m.bonds.breakEvents, each);
    io.section("suction");
    io.pods(m.suction_, m.hasSuctionMap);
    fields(io, m.suctionMap);
    io.records(m.suctionLog, each);
    io.section("effects");
    fields(io, m.effects);
}

void BondedClumpModel::write(ByteWriter& w) const { stateFields(w, *this); }
void BondedClumpModel::read(ByteReader& r) { stateFields(r, *this); }

void BondedClumpModel::checkConsistent(const Scene& s, const ByteReader& r) const {
    const std::size_t nd = s.disks.size();
    for (const auto& k : bonds.list)
        if (k.a < 0 || std::size_t(k.a) >= nd || k.b < 0 || std::size_t(k.b) >= nd)
            r.fail("inconsistent state: bond between disks out of range");
}

void BondedClumpModel::rebuildIndices(const Scene& s) { bonds.buildIndex(s); }

}  // namespace rockfill
