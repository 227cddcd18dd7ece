// Collision detection: a uniform cell grid with a Verlet margin. Pairs closer than the margin
// are kept as potential contacts; the list is rebuilt only when some body may have moved far
// enough to make a new contact (displacement bound > margin/2), so the cost stays O(N).
#pragma once
#include <vector>
#include "Math.hpp"

namespace rockfill {

class Scene;

class VerletGrid {
public:
    double verletDist = -0.5;   // > 0: absolute margin in m; < 0: that fraction of the mean radius
    long rebuilds = 0;

    // Rebuilds the pair lists when needed (or when forced); returns true when it rebuilt.
    bool update(Scene& s, bool force = false);
    double margin(const Scene& s) const;

private:
    friend struct Checkpoint;   // the reference positions decide the next rebuild: saved with the scene
    void rebuild(Scene& s);
    void buildBodyIndex(Scene& s);
    std::vector<double> x0_, y0_, th0_;   // body positions at the last rebuild
    std::vector<Vec2> wall0_;
    std::vector<int> cellStart_, cellDisk_, diskCell_;
    double margin_ = 0.0;
};

}  // namespace rockfill
