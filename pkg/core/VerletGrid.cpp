#include "VerletGrid.hpp"
#include <algorithm>
#include <cmath>
#include <cstdint>
#include "Error.hpp"
#include "Scene.hpp"

namespace rockfill {

double VerletGrid::margin(const Scene& s) const {
    if (!std::isfinite(verletDist) || verletDist == 0.0)
        throw InputError("GridCollider.verletDist = " + str(verletDist) + ": must be finite and non-zero");
    if (verletDist > 0.0) return verletDist;
    const auto& r = s.disks.r;
    if (r.empty()) return 0.0;
    double mean = 0.0;
    for (double v : r) mean += v;
    mean /= double(r.size());
    return -verletDist * mean;
}

bool VerletGrid::update(Scene& s, bool force) {
    const std::size_t nb = s.bodies.size();
    bool need = force || s.structureDirty || x0_.size() != nb || wall0_.size() != s.walls.size();
    if (!need) {
        // Displacement bound of every disk since the last rebuild: translation of its body plus
        // rotation times the body's bounding radius.
        double maxBody = 0.0;
        for (std::size_t b = 0; b < nb; ++b) {
            const double dx = s.bodies.x[b] - x0_[b], dy = s.bodies.y[b] - y0_[b];
            const double d = std::sqrt(dx * dx + dy * dy) + std::fabs(s.bodies.theta[b] - th0_[b]) * s.bodies.boundRadius[b];
            maxBody = std::max(maxBody, d);
        }
        double maxWall = 0.0;
        for (std::size_t w = 0; w < s.walls.size(); ++w)
            maxWall = std::max(maxWall, std::fabs(dot(s.walls[w].point - wall0_[w], s.walls[w].normal)));
        need = 2.0 * maxBody > margin_ || maxBody + maxWall > margin_;
    }
    if (need) rebuild(s);
    return need;
}

namespace {
inline std::uint64_t pairKey(int a, int b) { return (std::uint64_t(std::uint32_t(a)) << 32) | std::uint32_t(b); }
inline std::uint64_t keyOf(const DiskContact& k) { return pairKey(k.a, k.b); }
inline std::uint64_t keyOf(const WallContact& k) { return pairKey(k.wall, k.disk); }

// Moves the state of pairs that persist from `old` into `fresh` (both sorted by key): the whole
// record, so shear force, reference overlap un0, rolling moment and physics; new pairs get their
// physics from `makePhys` (and un0 = 0). Then `fresh` replaces `old`.
template <class Contact, class MakePhys>
void carryState(std::vector<Contact>& fresh, std::vector<Contact>& old, MakePhys makePhys) {
    std::size_t o = 0;
    for (auto& k : fresh) {
        const std::uint64_t key = keyOf(k);
        while (o < old.size() && keyOf(old[o]) < key) ++o;
        if (o < old.size() && keyOf(old[o]) == key)
            k = old[o];
        else
            makePhys(k);
    }
    old.swap(fresh);
}
}  // namespace

void VerletGrid::rebuild(Scene& s) {
    ++rebuilds;
    margin_ = margin(s);
    const auto& D = s.disks;
    const std::size_t nd = D.size();

    // ---- disk-disk pairs: counting sort of disks into cells of size 2 rmax + margin
    std::vector<DiskContact> fresh;
    if (nd > 1) {
        double xmin = D.x[0], xmax = D.x[0], ymin = D.y[0], ymax = D.y[0], rmax = 0.0;
        for (std::size_t i = 0; i < nd; ++i) {
            xmin = std::min(xmin, D.x[i]); xmax = std::max(xmax, D.x[i]);
            ymin = std::min(ymin, D.y[i]); ymax = std::max(ymax, D.y[i]);
            rmax = std::max(rmax, D.r[i]);
        }
        if (!std::isfinite(xmin + xmax + ymin + ymax))
            throw SimulationError("non-finite disk position found while building the contact grid at step " + str(s.iter));
        double h = 2.0 * rmax + margin_;
        // Keep the cell count in O(N) even when a few disks are far apart.
        const double area = (xmax - xmin + h) * (ymax - ymin + h);
        h = std::max(h, std::sqrt(area / (4.0 * double(nd))));
        const long nx = long((xmax - xmin) / h) + 1, ny = long((ymax - ymin) / h) + 1;
        const std::size_t ncell = std::size_t(nx * ny);
        cellStart_.assign(ncell + 1, 0);
        diskCell_.resize(nd);
        for (std::size_t i = 0; i < nd; ++i) {
            const long cx = long((D.x[i] - xmin) / h), cy = long((D.y[i] - ymin) / h);
            diskCell_[i] = int(cy * nx + cx);
            ++cellStart_[diskCell_[i] + 1];
        }
        for (std::size_t c = 0; c < ncell; ++c) cellStart_[c + 1] += cellStart_[c];
        cellDisk_.resize(nd);
        std::vector<int> fill(cellStart_.begin(), cellStart_.end() - 1);
        for (std::size_t i = 0; i < nd; ++i) cellDisk_[fill[diskCell_[i]]++] = int(i);

        const double m = margin_;
        auto test = [&](int i, int j) {
            if (D.body[i] == D.body[j]) return;  // members of one clump never interact
            const double dx = D.x[j] - D.x[i], dy = D.y[j] - D.y[i];
            const double reach = D.r[i] + D.r[j] + m;
            if (dx * dx + dy * dy < reach * reach) {
                DiskContact k;
                k.a = std::min(i, j);
                k.b = std::max(i, j);
                fresh.push_back(k);
            }
        };
        // Half stencil: own cell, then E, NE, N, NW neighbours.
        static const int sx[4] = {1, 1, 0, -1}, sy[4] = {0, 1, 1, 1};
        for (long cy = 0; cy < ny; ++cy)
            for (long cx = 0; cx < nx; ++cx) {
                const long c = cy * nx + cx;
                for (int p = cellStart_[c]; p < cellStart_[c + 1]; ++p) {
                    const int i = cellDisk_[p];
                    for (int q = p + 1; q < cellStart_[c + 1]; ++q) test(i, cellDisk_[q]);
                    for (int k = 0; k < 4; ++k) {
                        const long ox = cx + sx[k], oy = cy + sy[k];
                        if (ox < 0 || ox >= nx || oy >= ny) continue;
                        const long o = oy * nx + ox;
                        for (int q = cellStart_[o]; q < cellStart_[o + 1]; ++q) test(i, cellDisk_[q]);
                    }
                }
            }
        std::sort(fresh.begin(), fresh.end(), [](const DiskContact& u, const DiskContact& v) { return keyOf(u) < keyOf(v); });
    }
    carryState(fresh, s.contacts, [&](DiskContact& k) { k.phys = s.diskPairPhys(k.a, k.b); });

    // ---- wall-disk pairs: walls are few, test every disk against each
    std::vector<WallContact> wfresh;
    for (std::size_t w = 0; w < s.walls.size(); ++w) {
        const Wall& W = s.walls[w];
        for (std::size_t i = 0; i < nd; ++i) {
            const double dist = dot(Vec2(D.x[i], D.y[i]) - W.point, W.normal);
            if (dist < D.r[i] + margin_) {
                WallContact k;
                k.wall = int(w);
                k.disk = int(i);
                wfresh.push_back(k);
            }
        }
    }
    carryState(wfresh, s.wallContacts, [&](WallContact& k) { k.phys = s.wallPairPhys(k.wall, k.disk); });

    // ---- remember positions for the displacement bound
    x0_ = s.bodies.x;
    y0_ = s.bodies.y;
    th0_ = s.bodies.theta;
    wall0_.resize(s.walls.size());
    for (std::size_t w = 0; w < s.walls.size(); ++w) wall0_[w] = s.walls[w].point;
    buildBodyIndex(s);
    s.structureDirty = false;
}

void VerletGrid::buildBodyIndex(Scene& s) {
    const std::size_t nb = s.bodies.size();
    auto& start = s.bodyContactStart;
    auto& entry = s.bodyContactEntry;
    start.assign(nb + 1, 0);
    for (const auto& k : s.contacts) {
        ++start[s.disks.body[k.a] + 1];
        ++start[s.disks.body[k.b] + 1];
    }
    for (const auto& k : s.wallContacts) ++start[s.disks.body[k.disk] + 1];
    for (std::size_t b = 0; b < nb; ++b) start[b + 1] += start[b];
    entry.resize(start[nb]);
    std::vector<int> fill(start.begin(), start.end() - 1);
    // Entries per body in a fixed order (contact index order): the force sum per body is then
    // the same whatever the thread count.
    for (std::size_t c = 0; c < s.contacts.size(); ++c) {
        entry[fill[s.disks.body[s.contacts[c].a]]++] = int(2 * c);
        entry[fill[s.disks.body[s.contacts[c].b]]++] = int(2 * c + 1);
    }
    for (std::size_t c = 0; c < s.wallContacts.size(); ++c) entry[fill[s.disks.body[s.wallContacts[c].disk]]++] = -int(c) - 1;
}

}  // namespace rockfill
