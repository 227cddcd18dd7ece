// A parallel bond between two disks of different clumps of one grain (Potyondy & Cundall 2004,
// 2D, unit thickness). Plain struct in a contiguous vector; it persists until it breaks.
#pragma once
#include <array>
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

    // Columns of the bond table (_rockfill.BOND_COLUMNS): x, y the bond point, nx, ny its normal.
    static constexpr std::array<const char*, 20> tableColumns{
        "a",      "b",     "grain", "intact", "x",  "y",       "nx",    "ny",             "fn",     "fs",
        "moment", "sigma", "tau",   "kn",     "ks", "tensile", "shear", "strengthFactor", "damage", "radius"};
};

// Strengths of a bond now. f1: the E1 factor of the current suction (passed in so that loops
// evaluate it once); the E3 factor is the bond's own; the E2 damage takes (1 - D) off both.
inline double bondStrengthFactor(const ParallelBond& k, double f1) { return k.strengthFactor * f1; }
inline double bondTensileStrength(const ParallelBond& k, double f1) {
    return k.tensile * bondStrengthFactor(k, f1) * (1.0 - k.damage);
}
inline double bondShearStrength(const ParallelBond& k, double f1) {
    return k.shear * bondStrengthFactor(k, f1) * (1.0 - k.damage);
}

// One breakage event (docs/parallel-bond.md): handed back as an event array.
struct BondBreakEvent {
    long iter;
    double time, labTime;
    int stage;
    int bond, a, b, grain;
    std::uint8_t mode;           // BondBreakMode
    double x, y;                 // bond point
    double sigma, tau, damage;   // at the break

    // Columns of the break table (_rockfill.BREAK_EVENT_COLUMNS), the fields in this order.
    static constexpr std::array<const char*, 14> tableColumns{
        "iter", "time", "labTime", "stage", "bond", "a", "b", "grain", "mode", "x", "y", "sigma", "tau", "damage"};
};

}  // namespace rockfill
