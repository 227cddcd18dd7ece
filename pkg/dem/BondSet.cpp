#include "BondSet.hpp"
#include <algorithm>
#include <cmath>
#include <numeric>
#include "../core/Scene.hpp"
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

long BondSet::intact() const {
    long n = 0;
    for (const auto& k : list) n += k.intact;
    return n;
}

std::vector<std::uint64_t> BondSet::keys() const {
    std::vector<std::uint64_t> v;
    v.reserve(list.size());
    for (const auto& k : list) v.push_back(key(k.a, k.b));
    std::sort(v.begin(), v.end());
    return v;
}

void BondSet::buildIndex(const Scene& s) {
    const std::size_t nb = s.bodies.size();
    const std::vector<int>& body = s.disks.body;
    bodyStart.assign(nb + 1, 0);
    for (const auto& k : list) {
        ++bodyStart[body[k.a] + 1];
        ++bodyStart[body[k.b] + 1];
    }
    for (std::size_t b = 0; b < nb; ++b) bodyStart[b + 1] += bodyStart[b];
    bodyEntry.resize(bodyStart[nb]);
    std::vector<int> fill(bodyStart.begin(), bodyStart.end() - 1);
    for (std::size_t i = 0; i < list.size(); ++i) {
        bodyEntry[fill[body[list[i].a]]++] = int(2 * i);
        bodyEntry[fill[body[list[i].b]]++] = int(2 * i + 1);
    }
}

void BondSet::setStrengthFactors(const Scene& s, const EffectParams& e) {
    if (!e.e3()) {
        for (auto& k : list) k.strengthFactor = 1.0;
        return;
    }
    const auto d = grainDiameters(s);
    for (auto& k : list) k.strengthFactor = weibullStrengthFactor(e, std::uint64_t(k.grain), d[k.grain]);
}

std::vector<int> BondSet::fragmentLabels(const Scene& s) const {
    const std::size_t nb = s.bodies.size();
    std::vector<int> parent(nb);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](int x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    for (const auto& k : list) {
        if (!k.intact) continue;
        const int ra = find(s.disks.body[k.a]), rb = find(s.disks.body[k.b]);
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

void BondSet::recordBreaks(Scene& s) {
    for (std::size_t i = 0; i < list.size(); ++i)
        if (list[i].brokeNow != NotBroken) recordBreak(s, i, s.labTime);
}

void BondSet::recordBreak(Scene& s, std::size_t i, double atLabTime) {
    ParallelBond& k = list[i];
    if (s.trackEnergy) s.energy.bondBreakage += Law2_ScGeom2D_BondedClumpPhys_ParallelBond::elasticEnergy(k);
    breakEvents.push_back(BondBreakEvent{s.iter, s.time, atLabTime, s.stage, int(i), k.a, k.b, k.grain, k.brokeNow, k.point.x,
                                         k.point.y, k.sigma, k.tau, k.damage});
    k.brokeNow = NotBroken;
    k.fn = k.fs = k.moment = k.sigma = k.tau = 0.0;
    k.force = Vec2();
}

void BondSet::addStiffness(const Scene& s, BodyStiffness& stiffness) const {
    const DiskArrays& D = s.disks;
    for (const auto& k : list) {
        if (!k.intact) continue;
        const Vec2 pa(D.x[k.a], D.y[k.a]), pb(D.x[k.b], D.y[k.b]);
        Vec2 n = pb - pa;
        n = n * (1.0 / norm(n));
        const Vec2 point = pa + n * D.r[k.a];
        FrictPhys p;
        p.kn = k.kn * k.area;
        p.ks = k.ks * k.area;
        stiffness.add(D.body[k.a], p, point, n);
        stiffness.add(D.body[k.b], p, point, n);
        stiffness.kr[D.body[k.a]] += k.kn * k.inertia;
        stiffness.kr[D.body[k.b]] += k.kn * k.inertia;
    }
}

void BondSet::addForceMagnitudes(double& sum, long& count) const {
    for (const auto& k : list)
        if (k.intact) {
            sum += norm(k.force);
            ++count;
        }
}

double BondSet::elasticEnergy() const {
    double e = 0.0;
    for (const auto& k : list)
        if (k.intact) e += Law2_ScGeom2D_BondedClumpPhys_ParallelBond::elasticEnergy(k);
    return e;
}

}  // namespace rockfill
