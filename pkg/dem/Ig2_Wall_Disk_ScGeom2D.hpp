// Geometry functor: wall (an infinite rigid line, one-sided) meets disk. The wall's normal
// points into the domain; a disk touches it when its centre is closer than its radius.
#pragma once
#include "ScGeom2D.hpp"

namespace rockfill {

struct Ig2_Wall_Disk_ScGeom2D {
    // Returns false when the disk does not overlap the wall, or, with gap > 0, when it is further
    // from it than that gap (as Ig2_Disk_Disk_ScGeom2D::go).
    static inline bool go(Vec2 wallPoint, Vec2 wallNormal, Vec2 c, double r, ScGeom2D& g, double gap = 0.0) {
        const double dist = dot(c - wallPoint, wallNormal);
        if (dist >= r + gap) return false;
        g.penetration = r - dist;
        g.normal = wallNormal;
        g.contactPoint = c - wallNormal * (r - 0.5 * g.penetration);
        return true;
    }
};

}  // namespace rockfill
