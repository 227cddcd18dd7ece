// Mass, centroid and inertia of a rigid clump of disks (unit thickness), from its members with
// the parallel-axis theorem. Members must not overlap: an overlap would count its area twice.
#pragma once
#include <vector>
#include "Math.hpp"

namespace rockfill {

struct MassProperties {
    double mass = 0.0;
    Vec2 centroid;
    double inertia = 0.0;  // about the centroid
};

// Disk of radius r, density rho, unit thickness: m = rho*pi*r^2, I = m r^2 / 2.
inline double diskMass(double rho, double r) { return rho * M_PI * r * r; }
inline double diskInertia(double m, double r) { return 0.5 * m * r * r; }

// Throws InputError when members overlap by more than relTol * min radius, or any radius/density
// is not positive.
MassProperties clumpMassProperties(const std::vector<Vec2>& centres, const std::vector<double>& radii,
                                   const std::vector<double>& densities, double relTol = 1e-9);

}  // namespace rockfill
