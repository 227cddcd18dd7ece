#include "StabilityGuard.hpp"
#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>
#include "../core/EngineRegistry.hpp"
#include "../core/Scene.hpp"
#include "NewtonIntegrator.hpp"

namespace rockfill {

namespace {
const EngineRegistration<StabilityGuard> registration([](auto& io, auto& e) {
    io.pods(e.interval, e.maxOverlap, e.maxStepFraction, e.dtFactor, e.energyGrowth);
    io.pods(e.history.valid, e.history.iter, e.history.energy, e.history.wallWork, e.history.momentX, e.history.momentY);
});

constexpr std::size_t kNamed = 3;  // bodies named in a diagnostic

std::string num(double v) {
    std::ostringstream o;
    o.precision(6);
    o << v;
    return o.str();
}

std::string bodyText(const Scene& s, int b) {
    const RigidBodyArrays& B = s.bodies;
    const int first = B.firstDisk[b], n = B.nDisks[b];
    const std::string disks = n == 1 ? "disk " + str(first) : "disks " + str(first) + "-" + str(first + n - 1);
    return "body " + str(b) + " (" + disks + ") at (" + num(B.x[b]) + ", " + num(B.y[b]) + ") m, velocity (" + num(B.vx[b]) +
           ", " + num(B.vy[b]) + ") m/s, angular velocity " + num(B.omega[b]) + " rad/s";
}

std::vector<int> membersOf(const Scene& s, const std::vector<int>& bodies) {
    std::vector<int> d;
    for (int b : bodies)
        for (int i = 0; i < s.bodies.nDisks[b]; ++i) d.push_back(s.bodies.firstDisk[b] + i);
    return d;
}

[[noreturn]] void stop(const Scene& s, const std::string& criterion, const std::string& detail, const std::vector<int>& bodies,
                       std::vector<int> disks) {
    std::string msg = "stability guard: " + criterion + " criterion failed at step " + str(s.iter) + " (time " + num(s.time) +
                      " s): " + detail;
    for (int b : bodies) msg += "; " + bodyText(s, b);
    msg += ". The run is stopped before it writes a bad state (docs/checkpoint.md)";
    throw StabilityError(msg, s.iter, criterion, bodies, std::move(disks));
}

// The (up to kNamed) bodies with the largest scores, largest first.
std::vector<int> worstBodies(std::vector<std::pair<double, int>> scored) {
    const std::size_t n = std::min(kNamed, scored.size());
    std::partial_sort(scored.begin(), scored.begin() + long(n), scored.end(),
                      [](const auto& u, const auto& v) { return u.first > v.first || (u.first == v.first && u.second < v.second); });
    std::vector<int> ids;
    for (std::size_t i = 0; i < n; ++i) ids.push_back(scored[i].second);
    return ids;
}

bool finite(double v) { return std::isfinite(v); }
bool finite(Vec2 v) { return std::isfinite(v.x) && std::isfinite(v.y); }

void checkFinite(const Scene& s) {
    const RigidBodyArrays& B = s.bodies;
    std::vector<int> bad;
    std::string fields;
    for (std::size_t b = 0; b < B.size(); ++b) {
        const std::pair<const char*, double> q[] = {{"x", B.x[b]},   {"y", B.y[b]},   {"theta", B.theta[b]},
                                                    {"vx", B.vx[b]}, {"vy", B.vy[b]}, {"omega", B.omega[b]},
                                                    {"fx", B.fx[b]}, {"fy", B.fy[b]}, {"torque", B.torque[b]}};
        bool ok = true;
        for (const auto& [name, v] : q)
            if (!finite(v)) {
                if (bad.empty()) fields += std::string(fields.empty() ? "" : ", ") + name + " = " + num(v);
                ok = false;
            }
        if (!ok) {
            if (bad.size() < kNamed) bad.push_back(int(b));
            else break;
        }
    }
    if (!bad.empty())
        stop(s, "non-finite", "NaN or inf in the state of body " + str(bad[0]) + " (" + fields + ")", bad, membersOf(s, bad));
    for (std::size_t w = 0; w < s.walls.size(); ++w) {
        const Wall& W = s.walls[w];
        if (!finite(W.point) || !finite(W.velocity) || !finite(W.force))
            stop(s, "non-finite", "NaN or inf in wall " + str(w) + ": point (" + num(W.point.x) + ", " + num(W.point.y) +
                                      "), velocity (" + num(W.velocity.x) + ", " + num(W.velocity.y) + "), force (" +
                                      num(W.force.x) + ", " + num(W.force.y) + ")",
                 {}, {});
    }
}

void checkTimeStep(const Scene& s, double factor) {
    if (!(factor > 0.0) || s.physDirty) return;  // physics about to be refreshed: checked at the next check
    const CriticalStep c = s.criticalStep();
    if (s.dt() > factor * c.dt) {
        std::vector<int> b;
        if (c.body >= 0) b.push_back(c.body);
        stop(s, "time step", "dt = " + num(s.dt()) + " s exceeds " + num(factor) + " x the critical step " + num(c.dt) +
                                 " s (docs/engine.md); the critical step is set by the body named",
             b, membersOf(s, b));
    }
}

void checkSpeed(const Scene& s, double maxFraction) {
    if (!(maxFraction > 0.0)) return;
    const RigidBodyArrays& B = s.bodies;
    std::vector<std::pair<double, int>> scored;
    double worst = 0.0;
    for (std::size_t b = 0; b < B.size(); ++b) {
        double rmin = s.disks.r[B.firstDisk[b]];
        for (int d = B.firstDisk[b]; d < B.firstDisk[b] + B.nDisks[b]; ++d) rmin = std::min(rmin, s.disks.r[d]);
        const double move = (std::hypot(B.vx[b], B.vy[b]) + std::fabs(B.omega[b]) * B.boundRadius[b]) * s.dt();
        const double f = move / rmin;
        worst = std::max(worst, f);
        if (f > maxFraction) scored.emplace_back(f, int(b));
    }
    if (scored.empty()) return;
    const auto bodies = worstBodies(scored);
    stop(s, "speed", str(scored.size()) + " bodies move more than " + num(maxFraction) +
                         " of their smallest disk radius per step (worst: " + num(worst) + ")",
         bodies, membersOf(s, bodies));
}

void checkOverlap(const Scene& s, double maxOverlap) {
    if (!(maxOverlap > 0.0)) return;
    const DiskArrays& D = s.disks;
    double worst = 0.0;
    int wa = -1, wb = -1, wwall = -1;
    for (const auto& k : s.contacts) {
        if (!k.touching) continue;
        const double dist = std::hypot(D.x[k.b] - D.x[k.a], D.y[k.b] - D.y[k.a]);
        // The elastic overlap un - un0: a contact whose stiffness rose with its force kept
        // (Scene::setMaterial) sits deeper by un0 at the same force.
        const double f = (D.r[k.a] + D.r[k.b] - dist - k.un0) / std::min(D.r[k.a], D.r[k.b]);
        if (f > worst) worst = f, wa = k.a, wb = k.b, wwall = -1;
    }
    for (const auto& k : s.wallContacts) {
        if (!k.touching) continue;
        const Wall& w = s.walls[k.wall];
        const double f = (D.r[k.disk] - dot(Vec2(D.x[k.disk], D.y[k.disk]) - w.point, w.normal) - k.un0) / D.r[k.disk];
        if (f > worst) worst = f, wa = k.disk, wb = -1, wwall = k.wall;
    }
    if (worst <= maxOverlap) return;
    std::vector<int> bodies{D.body[wa]}, disks{wa};
    if (wb >= 0) {
        bodies.push_back(D.body[wb]);
        disks.push_back(wb);
    }
    const std::string who = wb >= 0 ? "disks " + str(wa) + " and " + str(wb) : "disk " + str(wa) + " and wall " + str(wwall);
    stop(s, "overlap", who + " overlap by " + num(worst) + " of the smaller radius (allowed " + num(maxOverlap) + ")", bodies,
         disks);
}

Vec2 gravityOf(const Scene& s) {
    for (const auto& e : s.engines)
        if (auto* n = dynamic_cast<const NewtonIntegrator*>(e.get())) return n->gravity;
    return Vec2();
}
}  // namespace

void StabilityGuard::validate() const {
    if (interval < 1) throw InputError("StabilityGuard.interval = " + str(interval) + ": must be >= 1");
    requireFinite("StabilityGuard.maxOverlap", maxOverlap);
    requireFinite("StabilityGuard.maxStepFraction", maxStepFraction);
    requireFinite("StabilityGuard.dtFactor", dtFactor);
    requireFinite("StabilityGuard.energyGrowth", energyGrowth);
}

void StabilityGuard::check(const Scene& s) const {
    validate();
    checkFinite(s);
    checkTimeStep(s, dtFactor);
    checkSpeed(s, maxStepFraction);
    checkOverlap(s, maxOverlap);
}

void StabilityGuard::action(Scene& s) {
    if (interval < 1) validate();  // throws: a modulo by zero would not
    // Work of the walls on the bodies in this step (the integrator has just moved them).
    if (energyGrowth > 0.0)
        for (const auto& w : s.walls) history.wallWork -= dot(w.force, w.velocity) * s.dt();
    if (s.iter % interval != 0) return;
    check(s);
    checkEnergy(s);
}

void StabilityGuard::checkEnergy(const Scene& s) {
    if (!(energyGrowth > 0.0)) return;
    const RigidBodyArrays& B = s.bodies;
    double mx = 0.0, my = 0.0, mass = 0.0, rmean = 0.0;
    for (std::size_t b = 0; b < B.size(); ++b) {
        if (!(B.blocked[b] & BlockX)) mx += B.mass[b] * B.x[b];
        if (!(B.blocked[b] & BlockY)) my += B.mass[b] * B.y[b];
        mass += B.mass[b];
    }
    for (double r : s.disks.r) rmean += r;
    rmean /= std::max<std::size_t>(s.disks.size(), 1);
    const double energy = s.kineticEnergy() + s.elasticEnergy();
    if (history.valid) {
        // Gravity is uniform: its work is g . (change of sum m x) over the free degrees of freedom.
        const Vec2 g = gravityOf(s);
        const double work = history.wallWork + g.x * (mx - history.momentX) + g.y * (my - history.momentY);
        // Floor: every body moving a millionth of the mean radius per step (a scene at rest has
        // no energy to grow from), with the inertial mass of the kinetic energy.
        const double v = 1e-6 * rmean / s.dt();
        const double floor = 0.5 * s.densityScaling() * mass * v * v;
        const double allowed = energyGrowth * (history.energy + std::max(work, 0.0) + floor);
        if (energy > allowed) {
            std::vector<std::pair<double, int>> ke;
            for (std::size_t b = 0; b < B.size(); ++b)
                ke.emplace_back(B.mass[b] * (B.vx[b] * B.vx[b] + B.vy[b] * B.vy[b]) + B.inertia[b] * B.omega[b] * B.omega[b],
                                int(b));
            const auto bodies = worstBodies(ke);
            stop(s, "energy", "kinetic + elastic energy " + num(energy) + " J exceeds " + num(energyGrowth) + " x (" +
                                  num(history.energy) + " J at step " + str(history.iter) + " + work of walls and gravity " +
                                  num(work) + " J + floor " + num(floor) + " J): energy made by the integration; the "
                                  "bodies named have the largest kinetic energy",
                 bodies, membersOf(s, bodies));
        }
    }
    history = History{true, s.iter, energy, 0.0, mx, my};
}

void checkStability(const Scene& s) {
    for (const auto& e : s.engines)
        if (auto* g = dynamic_cast<const StabilityGuard*>(e.get())) return g->check(s);
    StabilityGuard().check(s);
}

}  // namespace rockfill
