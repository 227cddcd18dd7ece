// A parallel bond between two disks of different clumps of one grain (Potyondy & Cundall 2004,
// 2D, unit thickness). Plain struct in a contiguous vector; it persists until it breaks.
#pragma once
#include <cstdint>
#include "../core/Math.hpp"

namespace rockfill {

enum BondBreakMode : std::uint8_t { NotBroken = 0, BrokenTension = 1, BrokenShear = 2 };

struct ParallelBond {
    int a = -1, b = -1;          // disks
    int grain = -1;
    double radius = 0.0;         // R = lambda * min(rA, rB)             [m]
    double area = 0.0;           // A = 2 R t                             [m^2]
    double inertia = 0.0;        // I = (2/3) R^3 t                       [m^4]
    double kn = 0.0, ks = 0.0;   // stiffness, stress per displacement    [Pa/m]
    double knRatio = 1.0;        // ks / kn of the materials (kept when suction changes kn)
    double tensile = 0.0;        // sigma_c from the materials            [Pa]
    double shear = 0.0;          // tau_c                                 [Pa]
    double strengthFactor = 1.0; // E3: Weibull factor of the grain
    double damage = 0.0;         // E2: stress-corrosion damage D in [0, 1]
    double fn = 0.0;             // normal force, compression positive    [N]
    double fs = 0.0;             // shear force along the tangent         [N]
    double moment = 0.0;         // bending moment on b                   [N m]
    double sigma = 0.0, tau = 0.0;  // peak stresses at the last step     [Pa]
    Vec2 point, normal, force;   // force on b; a receives -force and -moment
    std::uint8_t intact = 1;
    std::uint8_t brokeNow = NotBroken;  // set in the step it breaks, for the event log
};

// One breakage event (docs/parallel-bond.md): handed back as an event array.
struct BondBreakEvent {
    long iter;
    double time, labTime;
    int stage;
    int bond, a, b, grain;
    std::uint8_t mode;
    double x, y;
    double sigma, tau, damage;
};

// One change of suction (flooding, wetting, drying), logged.
struct SuctionChange {
    long iter;
    double time, labTime;
    int stage;
    double before, after;        // Pa
    double bondKn;               // stiffness given to the bonds, Pa/m (0: map not used)
};

}  // namespace rockfill
