#include "ClumpMassProperties.hpp"
#include <algorithm>
#include "Error.hpp"

namespace rockfill {

MassProperties clumpMassProperties(const std::vector<Vec2>& c, const std::vector<double>& r,
                                   const std::vector<double>& rho, double relTol) {
    const std::size_t n = r.size();
    if (n == 0) throw InputError("clump members: 0 given; a clump needs at least 1 disk");
    if (c.size() != n || rho.size() != n)
        throw InputError("clump members: centres (" + str(c.size()) + "), radii (" + str(n) +
                         ") and densities (" + str(rho.size()) + ") must have equal lengths");
    for (std::size_t i = 0; i < n; ++i) {
        requireFinite("disk centre x", c[i].x);
        requireFinite("disk centre y", c[i].y);
        requirePositive("disk radius", r[i]);
        requirePositive("disk density", rho[i]);
    }
    // Pairwise overlap check; clumps are small (tens of members), so O(n^2) is fine.
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = i + 1; j < n; ++j) {
            const double d = norm(c[j] - c[i]);
            const double overlap = r[i] + r[j] - d;
            if (overlap > relTol * std::min(r[i], r[j]))
                throw InputError("clump members " + str(i) + " and " + str(j) + " overlap by " + str(overlap) +
                                 " m: overlapping members would count their common area twice; allowed overlap <= " +
                                 str(relTol) + " * min radius");
        }
    MassProperties p;
    Vec2 moment;
    for (std::size_t i = 0; i < n; ++i) {
        const double m = diskMass(rho[i], r[i]);
        p.mass += m;
        moment += c[i] * m;
    }
    p.centroid = moment * (1.0 / p.mass);
    for (std::size_t i = 0; i < n; ++i) {
        const double m = diskMass(rho[i], r[i]);
        const Vec2 d = c[i] - p.centroid;
        p.inertia += diskInertia(m, r[i]) + m * dot(d, d);
    }
    return p;
}

}  // namespace rockfill
