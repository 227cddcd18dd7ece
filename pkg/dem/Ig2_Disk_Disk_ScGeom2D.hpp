// Geometry functor: disk meets disk. Pure kernel, inlined into the interaction loop.
#pragma once
#include "ScGeom2D.hpp"

namespace rockfill {

struct Ig2_Disk_Disk_ScGeom2D {
    // Returns false (and leaves g untouched) when the disks do not overlap, or, with gap > 0,
    // when they are further apart than that gap (a contact whose reference overlap is -gap still
    // carries force there: Law2_ScGeom2D_FrictPhys_CundallStrack).
    static inline bool go(Vec2 a, double ra, Vec2 b, double rb, ScGeom2D& g, double gap = 0.0) {
        const Vec2 d = b - a;
        const double d2 = dot(d, d);
        const double rs = ra + rb + gap;
        if (d2 >= rs * rs) return false;
        const double dist = std::sqrt(d2);
        g.penetration = ra + rb - dist;
        g.normal = d * (1.0 / dist);
        g.contactPoint = a + g.normal * (ra - 0.5 * g.penetration);
        return true;
    }
    // Geometry whether or not the disks overlap (a bond holds them across a gap):
    // penetration < 0 is the gap. The centres must not coincide.
    static inline void always(Vec2 a, double ra, Vec2 b, double rb, ScGeom2D& g) {
        const Vec2 d = b - a;
        const double dist = std::sqrt(dot(d, d));
        g.penetration = ra + rb - dist;
        g.normal = d * (1.0 / dist);
        g.contactPoint = a + g.normal * (ra - 0.5 * g.penetration);
    }
};

}  // namespace rockfill
