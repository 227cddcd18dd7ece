// Contact geometry in the plane (YADE's ScGeom, reduced to 2D).
#pragma once
#include "../core/Math.hpp"

namespace rockfill {

struct ScGeom2D {
    Vec2 normal;          // unit, from body A (or the wall) towards body B (the disk)
    Vec2 contactPoint;    // middle of the overlap
    double penetration;   // un = overlap depth, > 0 when touching
    Vec2 tangent() const { return {-normal.y, normal.x}; }
};

}  // namespace rockfill
