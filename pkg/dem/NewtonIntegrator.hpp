// Leapfrog integration of rigid bodies (free disks and clumps: x, y, theta) with Cundall's
// local non-viscous damping per degree of freedom: F <- F - alpha |F| sign(v) (docs/engine.md).
// Walls move with their prescribed velocities. Members of clumps follow their body.
#pragma once
#include "../core/Engine.hpp"
#include "../core/Math.hpp"

namespace rockfill {

class NewtonIntegrator : public Engine {
public:
    double damping = 0.7;
    Vec2 gravity;
    void action(Scene& s) override;
    std::string className() const override { return "NewtonIntegrator"; }

private:
    template <bool Energy>
    void integrate(Scene& s);
};

}  // namespace rockfill
