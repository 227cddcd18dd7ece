#include "NewtonIntegrator.hpp"
#include <cmath>
#include "../core/EngineRegistry.hpp"
#include "../core/Error.hpp"
#include "../core/Scene.hpp"

namespace rockfill {

namespace {
const EngineRegistration<NewtonIntegrator> registration([](auto& io, auto& e) { io.pods(e.damping, e.gravity); });
}  // namespace

void NewtonIntegrator::action(Scene& s) {
    requireRange("NewtonIntegrator.damping", damping, 0.0, 1.0);
    if (s.trackEnergy)
        integrate<true>(s);
    else
        integrate<false>(s);
}

namespace {
// One degree of freedom: damped force, velocity and position update. Returns the damping work.
template <bool Energy>
inline double advance(double f, double inv, double alpha, double dt, double& v, double& x) {
    const double fd = f - alpha * std::fabs(f) * sgn(v);
    const double v0 = v;
    v += fd * inv * dt;
    x += v * dt;
    if (Energy) return alpha * std::fabs(f) * std::fabs(0.5 * (v0 + v)) * dt;
    return 0.0;
}
}  // namespace

template <bool Energy>
void NewtonIntegrator::integrate(Scene& s) {
    RigidBodyArrays& B = s.bodies;
    const double dt = s.dt(), a = damping, gx = gravity.x, gy = gravity.y, f = s.densityScaling();
    const long nb = long(B.size());
    double dampWork = 0.0, gravWork = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : dampWork, gravWork) if (nb > 256)
    for (long b = 0; b < nb; ++b) {
        const double m = B.mass[b];
        const std::uint8_t blk = B.blocked[b];
        const double fx = B.fx[b] + m * gx, fy = B.fy[b] + m * gy;  // the true weight
        const double invM = 1.0 / (f * m);                          // the inertial mass (density scaling)
        const double x0 = B.x[b], y0 = B.y[b];
        if (!(blk & BlockX)) dampWork += advance<Energy>(fx, invM, a, dt, B.vx[b], B.x[b]);
        else B.x[b] += B.vx[b] * dt;   // blocked: velocity prescribed, not driven by forces
        if (!(blk & BlockY)) dampWork += advance<Energy>(fy, invM, a, dt, B.vy[b], B.y[b]);
        else B.y[b] += B.vy[b] * dt;
        if (!(blk & BlockRot))
            dampWork += advance<Energy>(B.torque[b], 1.0 / (f * B.inertia[b]), a, dt, B.omega[b], B.theta[b]);
        else B.theta[b] += B.omega[b] * dt;
        // Gravity works only on the free degrees of freedom (a blocked one moves as prescribed).
        if (Energy) gravWork += m * ((blk & BlockX ? 0.0 : gx * (B.x[b] - x0)) + (blk & BlockY ? 0.0 : gy * (B.y[b] - y0)));
        s.updateMemberPositions(std::size_t(b));
    }
    double wallWork = 0.0;
    for (auto& w : s.walls) {
        // Work of the wall on the disks: the disks push on the wall with w.force.
        if (Energy) wallWork -= dot(w.force, w.velocity) * dt;
        w.point += w.velocity * dt;
    }
    if (Energy) {
        s.energy.dampingDissipated += dampWork;
        s.energy.gravityWork += gravWork;
        s.energy.wallWork += wallWork;
    }
}

}  // namespace rockfill
