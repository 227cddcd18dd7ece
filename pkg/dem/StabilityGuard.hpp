// Stability guard: an engine (last in the list) that stops a run going numerically wrong before
// it writes garbage. Every `interval` steps it checks, in this order (docs/checkpoint.md):
//   1. non-finite: NaN or inf in any body position, orientation, velocity or force, or in a wall;
//   2. time step: dt > dtFactor x the critical step of the current pairs (docs/engine.md);
//   3. speed: a body moving more than maxStepFraction of its smallest disk radius in one step;
//   4. overlap: a touching pair whose elastic overlap (un - un0) exceeds maxOverlap of the smaller radius;
//   5. energy: kinetic + elastic energy above energyGrowth x (its value at the previous check +
//      the work of walls and gravity since + a floor), i.e. energy made from nothing.
// A failed check throws StabilityError (Error.hpp) naming the step, the criterion and the bodies involved.
// Between checks it only sums the wall work (a few walls), so it can stay on in every run. It
// reads the scene and never changes it: a run is bit-identical with or without it.
#pragma once
#include <string>
#include "../core/Engine.hpp"
#include "../core/Error.hpp"

namespace rockfill {

class StabilityGuard : public Engine {
public:
    long interval = 100;            // steps between checks, >= 1
    double maxOverlap = 0.5;        // of the smaller radius; <= 0: off
    double maxStepFraction = 0.1;   // displacement per step / smallest member radius; <= 0: off
    double dtFactor = 1.1;          // dt allowed up to this x critical step; <= 0: off
    double energyGrowth = 1e3;      // allowed growth factor between checks; <= 0: off

    // What the energy check carries from one check to the next (saved in checkpoints).
    struct History {
        bool valid = false;
        long iter = 0;              // step of the last check
        double energy = 0.0;        // kinetic + elastic at the last check, J
        double wallWork = 0.0;      // work of the walls on the bodies since the last check, J
        double momentX = 0.0, momentY = 0.0;  // sum of m x, m y over free degrees of freedom then
    } history;

    void action(Scene& s) override;
    std::string className() const override { return "StabilityGuard"; }
    // Checks 1-4 on the current state (no history needed); throws StabilityError.
    void check(const Scene& s) const;
    void validate() const;

private:
    void checkEnergy(const Scene& s);
};

// Checks 1-4 with the settings of the scene's first StabilityGuard (the defaults without one):
// what a checkpoint writer runs before it replaces the last good checkpoint.
void checkStability(const Scene& s);

}  // namespace rockfill
