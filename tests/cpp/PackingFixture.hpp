// A random packing of free disks in a box (deterministic per seed), for tests that need many
// contacts.
#pragma once
#include <random>
#include "SceneFixture.hpp"

namespace rockfill::test {

// n disks on a jittered square lattice of spacing 2.2 rmax inside walls; radii in [0.8, 1] rmax;
// random velocities of magnitude up to vmax. Returns the wall ids (left, right, bottom, top).
inline void packingInBox(Scene& s, int n, double rmax, double vmax, const Material& m, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int mat = s.addMaterial(m);
    const int side = int(std::ceil(std::sqrt(double(n))));
    const double h = 2.05 * rmax, L = side * h;
    s.addWall(Vec2(0, 0), Vec2(1, 0), mat);
    s.addWall(Vec2(L, 0), Vec2(-1, 0), mat);
    s.addWall(Vec2(0, 0), Vec2(0, 1), mat);
    s.addWall(Vec2(0, L), Vec2(0, -1), mat);
    for (int i = 0; i < n; ++i) {
        const double r = rmax * (0.8 + 0.2 * u(rng));
        const double x = (i % side + 0.5) * h + 0.02 * rmax * (u(rng) - 0.5);
        const double y = (i / side + 0.5) * h + 0.02 * rmax * (u(rng) - 0.5);
        const int b = s.addDisk(Vec2(x, y), r, mat);
        s.setBodyVelocity(b, Vec2(vmax * (2 * u(rng) - 1), vmax * (2 * u(rng) - 1)), 0.0);
    }
}

}  // namespace rockfill::test
