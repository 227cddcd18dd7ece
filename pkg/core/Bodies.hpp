// Body storage, laid out for the hot loops (structure of arrays).
//
// Two levels, as in YADE: *disks* are the elementary shapes that touch; *rigid bodies* carry
// the mass and move. A free disk is a rigid body with one member; a clump is a rigid body with
// several. Members of a rigid body are contiguous in the disk arrays, so moving a body's members
// is a contiguous sweep.
#pragma once
#include <cstdint>
#include <vector>
#include "Math.hpp"

namespace rockfill {

// Bit flags of blocked degrees of freedom (YADE's blockedDOFs in 2D: x, y, rotation).
enum BlockedDOF : std::uint8_t { BlockX = 1, BlockY = 2, BlockRot = 4 };

struct DiskArrays {
    std::vector<double> x, y, r;        // current centre and radius
    std::vector<double> relx, rely;     // centre in the owner's body frame
    std::vector<int> body;              // owning rigid body
    std::vector<int> material;
    std::size_t size() const { return r.size(); }
};

struct RigidBodyArrays {
    std::vector<double> x, y, theta;          // centroid and orientation
    std::vector<double> vx, vy, omega;        // half-step (leapfrog) velocities
    std::vector<double> fx, fy, torque;       // accumulated generalized forces
    std::vector<double> mass, inertia;        // inertia about the centroid, per unit thickness
    std::vector<double> boundRadius;          // farthest member surface from the centroid
    std::vector<int> firstDisk, nDisks;
    std::vector<int> grain;                   // agglomerate label (-1: none)
    std::vector<std::uint8_t> blocked;
    std::size_t size() const { return mass.size(); }
    bool isClump(std::size_t i) const { return nDisks[i] > 1; }
};

}  // namespace rockfill
