// Interaction records: plain structs in contiguous vectors, one per potential contact pair
// found by the collider (within the Verlet distance). No heap object per contact.
#pragma once
#include <array>
#include <cstdint>
#include "FrictPhys.hpp"
#include "Math.hpp"

namespace rockfill {

struct DiskContact {
    int a = -1, b = -1;     // disk indices, a < b, different rigid bodies
    FrictPhys phys;
    double fn = 0.0, fs = 0.0;   // normal and shear force components (fs: state)
    double un0 = 0.0;            // reference overlap, m: Fn = kn (un - un0) (state; 0 but after
                                 // Scene::setMaterial(..., keepContactForces), reset when lost)
    Vec2 normal, point, force;   // force on b; a receives -force
    double rolling = 0.0;        // E5 rolling moment on b (a receives -rolling); 0 while E5 is off
    double slip = 0.0;           // Coulomb dissipation this step (energy tracking)
    std::uint8_t touching = 0;

    // Columns of the contact table (rockfill's Scene.contacts(), _rockfill.CONTACT_COLUMNS):
    // point, normal a->b, force on b, pair stiffness.
    static constexpr std::array<const char*, 12> tableColumns{"a",  "b",  "x",  "y",  "nx", "ny",
                                                              "fn", "fs", "fx", "fy", "kn", "ks"};
};

struct WallContact {
    int wall = -1, disk = -1;
    FrictPhys phys;
    double fn = 0.0, fs = 0.0;
    double un0 = 0.0;            // reference overlap, m, as in DiskContact
    Vec2 point, force;           // force on the disk; the wall receives -force
    double rolling = 0.0;        // E5 rolling moment on the disk; 0 while E5 is off
    double slip = 0.0;
    std::uint8_t touching = 0;

    // Columns of the wall contact table (_rockfill.WALL_CONTACT_COLUMNS): the wall's normal,
    // the force on the disk.
    static constexpr std::array<const char*, 11> tableColumns{"wall", "disk", "x",  "y",  "nx", "ny",
                                                              "fn",   "fs",   "fx", "fy", "kn"};
};

// A wall: an infinite rigid line, one-sided, normal pointing into the domain. Its motion is
// prescribed (velocity set by engines); it accumulates the force the disks exert on it.
struct Wall {
    Vec2 point, normal, velocity;
    int material = 0;
    Vec2 force;
    bool lateral = false;        // a side wall (E4 side-wall friction applies to it)
};

}  // namespace rockfill
