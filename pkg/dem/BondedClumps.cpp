// Scene operations of the bonded-clump law: bonding, bond properties, suction, effects,
// lab time (E2) and fragments. The per-step force law is in InteractionLoop.cpp.
#include <algorithm>
#include <cmath>
#include <numeric>
#include "../core/Error.hpp"
#include "../core/Scene.hpp"
#include "Ig2_Disk_Disk_ScGeom2D.hpp"
#include "Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys.hpp"
#include "Law2_ScGeom2D_BondedClumpPhys_ParallelBond.hpp"

namespace rockfill {

namespace {
// Equivalent diameter of each grain (sqrt(4 area / pi) of its disks), for E3.
std::vector<double> grainDiameters(const Scene& s) {
    int ng = 0;
    for (int g : s.bodies.grain) ng = std::max(ng, g + 1);
    std::vector<double> area(std::size_t(ng), 0.0);
    for (std::size_t d = 0; d < s.disks.size(); ++d) {
        const int g = s.bodies.grain[s.disks.body[d]];
        if (g >= 0) area[g] += M_PI * s.disks.r[d] * s.disks.r[d];
    }
    for (double& a : area) a = std::sqrt(4.0 * a / M_PI);
    return area;
}
}  // namespace

int Scene::bondGrains(double tolerance) {
    requireNonNegative("bonding tolerance", tolerance);
    grid.update(*this, true);
    double rmax = 0.0;
    for (double r : disks.r) rmax = std::max(rmax, r);
    if (tolerance * rmax > grid.margin(*this))
        throw InputError("bonding tolerance = " + str(tolerance) + ": tolerance * r_max = " + str(tolerance * rmax) +
                         " m exceeds the collider's Verlet margin " + str(grid.margin(*this)) +
                         " m; raise GridCollider.verletDist or lower the tolerance");
    std::vector<std::uint64_t> existing;
    existing.reserve(bonds.size());
    for (const auto& k : bonds) existing.push_back((std::uint64_t(k.a) << 32) | std::uint32_t(k.b));
    std::sort(existing.begin(), existing.end());
    const double kMap = hasSuctionMap ? suctionMap(suction_) : 0.0;
    int made = 0;
    for (const auto& c : contacts) {
        const int ba = disks.body[c.a], bb = disks.body[c.b];
        const int g = bodies.grain[ba];
        if (g < 0 || bodies.grain[bb] != g) continue;  // bonds never cross grains
        const Material& ma = materials[disks.material[c.a]];
        const Material& mb = materials[disks.material[c.b]];
        if (ma.type != MaterialType::BondedClumpMat || mb.type != MaterialType::BondedClumpMat) continue;
        const double gap = std::hypot(disks.x[c.b] - disks.x[c.a], disks.y[c.b] - disks.y[c.a]) - disks.r[c.a] - disks.r[c.b];
        if (gap > tolerance * std::min(disks.r[c.a], disks.r[c.b])) continue;
        const std::uint64_t key = (std::uint64_t(c.a) << 32) | std::uint32_t(c.b);
        if (std::binary_search(existing.begin(), existing.end(), key)) continue;
        ParallelBond k = Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys::makeBond(ma, mb, disks.r[c.a], disks.r[c.b]);
        k.a = c.a;
        k.b = c.b;
        k.grain = g;
        if (hasSuctionMap) {
            k.kn = kMap;
            k.ks = kMap * k.knRatio;
        }
        bonds.push_back(k);
        ++made;
    }
    refreshBondStrengthFactors();
    buildBondIndex();
    physDirty = true;  // the time step is checked again before the next step
    return made;
}

int Scene::addBond(int da, int db) {
    addBonds({{da, db}});
    return int(bonds.size()) - 1;
}

void Scene::addBonds(const std::vector<std::pair<int, int>>& pairs) {
    std::vector<std::uint64_t> keys;
    keys.reserve(bonds.size() + pairs.size());
    for (const auto& k : bonds) keys.push_back((std::uint64_t(k.a) << 32) | std::uint32_t(k.b));
    std::sort(keys.begin(), keys.end());
    std::vector<ParallelBond> fresh;
    for (const auto& [da, db] : pairs) {
        for (int d : {da, db})
            if (d < 0 || d >= int(disks.size()))
                throw IndexError("disk id = " + str(d) + ": no such disk; valid ids are 0.." + str(int(disks.size()) - 1));
        if (disks.body[da] == disks.body[db])
            throw InputError("bond between disks " + str(da) + " and " + str(db) + ": both belong to body " +
                             str(disks.body[da]) + "; members of one clump are never bonded");
        const Material& ma = materials[disks.material[da]];
        const Material& mb = materials[disks.material[db]];
        if (ma.type != MaterialType::BondedClumpMat || mb.type != MaterialType::BondedClumpMat)
            throw InputError("bond between disks " + str(da) + " and " + str(db) + ": both need a BondedClumpMat material (got " +
                             materialTypeName(ma.type) + ", " + materialTypeName(mb.type) + ")");
        const int a = std::min(da, db), b = std::max(da, db);
        const std::uint64_t key = (std::uint64_t(a) << 32) | std::uint32_t(b);
        const auto it = std::lower_bound(keys.begin(), keys.end(), key);
        if (it != keys.end() && *it == key)
            throw InputError("bond between disks " + str(a) + " and " + str(b) + ": already exists");
        keys.insert(it, key);
        ParallelBond k = Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys::makeBond(
            materials[disks.material[a]], materials[disks.material[b]], disks.r[a], disks.r[b]);
        k.a = a;
        k.b = b;
        k.grain = bodies.grain[disks.body[a]];
        if (hasSuctionMap) {
            k.kn = suctionMap(suction_);
            k.ks = k.kn * k.knRatio;
        }
        fresh.push_back(k);
    }
    // All pairs valid: only now does the scene change.
    bonds.insert(bonds.end(), fresh.begin(), fresh.end());
    refreshBondStrengthFactors();
    buildBondIndex();
    physDirty = true;
}

void Scene::buildBondIndex() {
    const std::size_t nb = bodies.size();
    bondBodyStart.assign(nb + 1, 0);
    for (const auto& k : bonds) {
        ++bondBodyStart[disks.body[k.a] + 1];
        ++bondBodyStart[disks.body[k.b] + 1];
    }
    for (std::size_t b = 0; b < nb; ++b) bondBodyStart[b + 1] += bondBodyStart[b];
    bondBodyEntry.resize(bondBodyStart[nb]);
    std::vector<int> fill(bondBodyStart.begin(), bondBodyStart.end() - 1);
    for (std::size_t i = 0; i < bonds.size(); ++i) {
        bondBodyEntry[fill[disks.body[bonds[i].a]]++] = int(2 * i);
        bondBodyEntry[fill[disks.body[bonds[i].b]]++] = int(2 * i + 1);
    }
}

void Scene::refreshBondStrengthFactors() {
    if (!effects.e3()) {
        for (auto& k : bonds) k.strengthFactor = 1.0;
        return;
    }
    const auto d = grainDiameters(*this);
    for (auto& k : bonds) k.strengthFactor = weibullStrengthFactor(effects, std::uint64_t(k.grain), d[k.grain]);
}

void Scene::setBondProperties(double kn, double ks, double tensile, double shear) {
    for (const auto& [name, v] : {std::pair<const char*, double>{"bond kn", kn}, {"bond ks", ks},
                                  {"bond tensile strength", tensile}, {"bond shear strength", shear}})
        if (!std::isfinite(v) || (v <= 0.0 && v != -1.0))
            throw InputError(std::string(name) + " = " + str(v) + ": must be > 0 (or -1 to leave it unchanged)");
    if (hasSuctionMap && (kn > 0.0 || ks > 0.0))
        throw InputError("bond kn = " + str(kn) + ", ks = " + str(ks) +
                         ": bond stiffness is set by the suction map while one is active; clear it first");
    for (auto& k : bonds) {
        if (kn > 0.0) k.kn = kn;
        if (ks > 0.0) k.ks = ks;
        if (kn > 0.0 || ks > 0.0) k.knRatio = k.ks / k.kn;
        if (tensile > 0.0) k.tensile = tensile;
        if (shear > 0.0) k.shear = shear;
    }
    physDirty = true;
}

long Scene::intactBonds() const {
    long n = 0;
    for (const auto& k : bonds) n += k.intact;
    return n;
}

// ---------------------------------------------------------------- suction
void Scene::setSuctionMap(const SuctionStiffnessMap& m) {
    m.validate();
    const double k = m(suction_);  // must be defined at the current suction
    suctionMap = m;
    hasSuctionMap = true;
    for (auto& b : bonds) {
        b.kn = k;
        b.ks = k * b.knRatio;
    }
    physDirty = true;
}

void Scene::clearSuctionMap() { hasSuctionMap = false; }

void Scene::setSuction(double psi) {
    requireNonNegative("suction [Pa]", psi);
    const double k = hasSuctionMap ? suctionMap(psi) : 0.0;  // throws before anything changes
    SuctionChange c{iter, time, labTime, stage, suction_, psi, k};
    suction_ = psi;
    if (hasSuctionMap) {
        for (auto& b : bonds) {
            b.kn = k;
            b.ks = k * b.knRatio;
        }
        physDirty = true;
    }
    suctionLog.push_back(c);
}

void Scene::setEffects(const EffectParams& e) {
    e.validate();
    const bool e3Changed = e.weibullModulus != effects.weibullModulus || e.weibullSize != effects.weibullSize ||
                           e.weibullSeed != effects.weibullSeed;
    const bool e4Changed = e.sideWallFriction != effects.sideWallFriction;
    effects = e;
    if (e3Changed) refreshBondStrengthFactors();
    if (e4Changed || e.e5()) physDirty = true;
    // The contact loop updates the stored rolling moments only while E5 is on, and the body sums
    // always add them: with E5 off they must be zero, so nothing acts, and E5 switched on again
    // starts from fresh moments.
    if (!e.e5()) {
        for (auto& k : contacts) k.rolling = 0.0;
        for (auto& k : wallContacts) k.rolling = 0.0;
    }
}

// ---------------------------------------------------------------- lab time (E2)
int Scene::advanceLabTime(double dtLab) {
    requirePositive("lab time increment [s]", dtLab);
    std::vector<std::pair<double, int>> broken;  // (lab time into the increment, bond)
    if (effects.e2()) {
        const double f1 = waterWeakeningFactor(effects, suction_);
        for (std::size_t i = 0; i < bonds.size(); ++i) {
            ParallelBond& k = bonds[i];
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
    for (const auto& [after, i] : broken) recordBreak(std::size_t(i), labTime + after);
    labTime += dtLab;
    return int(broken.size());
}

void Scene::recordBreaks() {
    for (std::size_t i = 0; i < bonds.size(); ++i)
        if (bonds[i].brokeNow != NotBroken) recordBreak(i, labTime);
}

void Scene::recordBreak(std::size_t i, double atLabTime) {
    ParallelBond& k = bonds[i];
    if (trackEnergy) energy.bondBreakage += Law2_ScGeom2D_BondedClumpPhys_ParallelBond::elasticEnergy(k);
    breakEvents.push_back(BondBreakEvent{iter, time, atLabTime, stage, int(i), k.a, k.b, k.grain, k.brokeNow, k.point.x,
                                         k.point.y, k.sigma, k.tau, k.damage});
    k.brokeNow = NotBroken;
    k.fn = k.fs = k.moment = k.sigma = k.tau = 0.0;  // the event keeps the stresses at the break
    k.force = Vec2();
}

// ---------------------------------------------------------------- fragments
std::vector<int> Scene::fragmentLabels() const {
    const std::size_t nb = bodies.size();
    std::vector<int> parent(nb);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](int x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    for (const auto& k : bonds) {
        if (!k.intact) continue;
        const int ra = find(disks.body[k.a]), rb = find(disks.body[k.b]);
        if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    }
    std::vector<int> label(nb, -1), relabel(nb, -1);
    int next = 0;
    for (std::size_t b = 0; b < nb; ++b) {
        const int r = find(int(b));
        if (relabel[r] < 0) relabel[r] = next++;
        label[b] = relabel[r];
    }
    return label;
}

}  // namespace rockfill
