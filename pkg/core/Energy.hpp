// Running energy account (optional, Scene::trackEnergy). Dissipations and works are cumulative
// since tracking was switched on; kinetic and elastic energies are computed on demand.
#pragma once

namespace rockfill {

struct EnergyTotals {
    double dampingDissipated = 0.0;  // J, Cundall local damping
    double frictionDissipated = 0.0; // J, Coulomb slip at contacts
    double gravityWork = 0.0;        // J, work of gravity on the bodies
    double wallWork = 0.0;           // J, work of moving walls on the bodies
    double bondBreakage = 0.0;       // J, elastic energy released by broken bonds
};

}  // namespace rockfill
