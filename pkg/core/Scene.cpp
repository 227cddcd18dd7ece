#include "Scene.hpp"
#include <algorithm>
#include <cmath>
#include <limits>
#include "ClumpMassProperties.hpp"
#include "Error.hpp"

namespace rockfill {

Scene::Scene() : model_(makeSceneModel()) {}
Scene::~Scene() = default;
Scene::Scene(Scene&&) noexcept = default;
Scene& Scene::operator=(Scene&&) noexcept = default;

SceneModel& Scene::model() {
    return const_cast<SceneModel&>(static_cast<const Scene&>(*this).model());
}

const SceneModel& Scene::model() const {
    if (!model_)
        throw SimulationError("scene without a constitutive model: none was registered (link pkg/dem, SceneModel.hpp)");
    return *model_;
}

// ---------------------------------------------------------------- building
int Scene::addMaterial(const Material& m) {
    m.validate();
    materials.push_back(m);
    return int(materials.size()) - 1;
}

void Scene::checkMaterial(int m) const {
    if (m < 0 || m >= int(materials.size()))
        throw IndexError("material id = " + str(m) + ": no such material; valid ids are 0.." +
                         str(int(materials.size()) - 1));
}
void Scene::checkBody(int b) const {
    if (b < 0 || b >= int(bodies.size()))
        throw IndexError("body id = " + str(b) + ": no such body; valid ids are 0.." + str(int(bodies.size()) - 1));
}
void Scene::checkWall(int w) const {
    if (w < 0 || w >= int(walls.size()))
        throw IndexError("wall id = " + str(w) + ": no such wall; valid ids are 0.." + str(int(walls.size()) - 1));
}

const Material& Scene::material(int id) const {
    checkMaterial(id);
    return materials[id];
}

void Scene::setMaterial(int id, const Material& m, bool keepContactForces) {
    checkMaterial(id);
    m.validate();
    if (m.density != materials[id].density)
        throw InputError(m.field("density") + " = " + str(m.density) + ": the density of material " + str(id) +
                         " cannot change once bodies use it (their masses are fixed); it is " +
                         str(materials[id].density));
    if (keepContactForces) {
        // The pairs of the current positions with their current (old) physics; the stored fn is
        // the last step's (or 0 before the first one), so the force is taken from the geometry.
        grid.update(*this);
        if (physDirty) refreshPhys();
    }
    materials[id] = m;
    if (keepContactForces) model().keepContactForces(*this, id);
    physDirty = true;  // the new pair physics, and the time step checked again, before the next step
}

int Scene::addDisk(Vec2 c, double r, int mat) {
    return addClump({c}, {r}, mat);
}

int Scene::addClump(const std::vector<Vec2>& c, const std::vector<double>& r, int mat) {
    checkMaterial(mat);
    const std::vector<double> rho(r.size(), materials[mat].density);
    const MassProperties mp = clumpMassProperties(c, r, rho);
    const int id = int(bodies.size());
    bodies.x.push_back(mp.centroid.x);
    bodies.y.push_back(mp.centroid.y);
    bodies.theta.push_back(0.0);
    bodies.vx.push_back(0.0);
    bodies.vy.push_back(0.0);
    bodies.omega.push_back(0.0);
    bodies.fx.push_back(0.0);
    bodies.fy.push_back(0.0);
    bodies.torque.push_back(0.0);
    bodies.mass.push_back(mp.mass);
    bodies.inertia.push_back(mp.inertia);
    bodies.firstDisk.push_back(int(disks.size()));
    bodies.nDisks.push_back(int(r.size()));
    bodies.grain.push_back(-1);
    bodies.blocked.push_back(0);
    double bound = 0.0;
    for (std::size_t i = 0; i < r.size(); ++i) {
        const Vec2 rel = c[i] - mp.centroid;
        disks.x.push_back(c[i].x);
        disks.y.push_back(c[i].y);
        disks.r.push_back(r[i]);
        disks.relx.push_back(rel.x);
        disks.rely.push_back(rel.y);
        disks.body.push_back(id);
        disks.material.push_back(mat);
        bound = std::max(bound, norm(rel) + r[i]);
    }
    bodies.boundRadius.push_back(bound);
    structureDirty = true;
    return id;
}

int Scene::addWall(Vec2 p, Vec2 n, int mat) {
    checkMaterial(mat);
    requireFinite("wall point x", p.x);
    requireFinite("wall point y", p.y);
    requireFinite("wall normal x", n.x);
    requireFinite("wall normal y", n.y);
    const double len = norm(n);
    if (!(len > 0.0)) throw InputError("wall normal = (0, 0): must be a non-zero vector");
    Wall w;
    w.point = p;
    w.normal = n * (1.0 / len);
    w.material = mat;
    walls.push_back(w);
    structureDirty = true;
    return int(walls.size()) - 1;
}

void Scene::setBodyVelocity(int b, Vec2 v, double w) {
    checkBody(b);
    requireFinite("velocity x", v.x);
    requireFinite("velocity y", v.y);
    requireFinite("angular velocity", w);
    bodies.vx[b] = v.x;
    bodies.vy[b] = v.y;
    bodies.omega[b] = w;
}

void Scene::setFreeDiskRadius(int d, double r) {
    if (d < 0 || d >= int(disks.size()))
        throw IndexError("disk id = " + str(d) + ": no such disk; valid ids are 0.." + str(int(disks.size()) - 1));
    requirePositive("disk radius", r);
    const int b = disks.body[d];
    if (bodies.nDisks[b] != 1)
        throw InputError("disk " + str(d) + " is a member of clump " + str(b) + ": only free disks can change radius");
    const double m = diskMass(materials[disks.material[d]].density, r);
    disks.r[d] = r;
    bodies.mass[b] = m;
    bodies.inertia[b] = diskInertia(m, r);
    bodies.boundRadius[b] = r;
    structureDirty = true;
}

double Scene::unbalancedForce() const {
    double body = 0.0, contact = 0.0;
    long nb = 0, nc = 0;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
        if (bodies.blocked[b] == (BlockX | BlockY | BlockRot)) continue;
        body += std::hypot(bodies.fx[b], bodies.fy[b]);
        ++nb;
    }
    for (const auto& k : contacts)
        if (k.touching) {
            contact += norm(k.force);
            ++nc;
        }
    for (const auto& k : wallContacts)
        if (k.touching) {
            contact += norm(k.force);
            ++nc;
        }
    model().addForceMagnitudes(contact, nc);
    if (nb == 0 || nc == 0 || contact == 0.0) return 0.0;
    return (body / nb) / (contact / nc);
}

double Scene::coordinationNumber() const {
    if (bodies.size() == 0) return 0.0;
    long n = 0;
    for (const auto& k : contacts) n += k.touching;
    return 2.0 * double(n) / double(bodies.size());
}

void Scene::setBodyBlocked(int b, std::uint8_t mask) {
    checkBody(b);
    if (mask > 7) throw InputError("blocked DOF mask = " + str(int(mask)) + ": allowed 0..7 (x=1, y=2, rotation=4)");
    bodies.blocked[b] = mask;
}

void Scene::setBodyGrain(int b, int g) {
    checkBody(b);
    if (g < -1) throw InputError("grain id = " + str(g) + ": must be >= 0, or -1 for none");
    bodies.grain[b] = g;
}

void Scene::setWallVelocity(int w, Vec2 v) {
    checkWall(w);
    requireFinite("wall velocity x", v.x);
    requireFinite("wall velocity y", v.y);
    walls[w].velocity = v;
}

void Scene::setWallLateral(int w, bool lateral) {
    checkWall(w);
    walls[w].lateral = lateral;
    physDirty = true;
}

void Scene::setWallPoint(int w, Vec2 p) {
    checkWall(w);
    requireFinite("wall point x", p.x);
    requireFinite("wall point y", p.y);
    walls[w].point = p;
}

void Scene::updateMemberPositions(std::size_t b) {
    const double c = std::cos(bodies.theta[b]), s = std::sin(bodies.theta[b]);
    const int first = bodies.firstDisk[b], last = first + bodies.nDisks[b];
    for (int d = first; d < last; ++d) {
        disks.x[d] = bodies.x[b] + c * disks.relx[d] - s * disks.rely[d];
        disks.y[d] = bodies.y[b] + s * disks.relx[d] + c * disks.rely[d];
    }
}

// ---------------------------------------------------------------- physics of pairs
FrictPhys Scene::diskPairPhys(int a, int b) const { return model().diskPairPhys(*this, a, b); }
FrictPhys Scene::wallPairPhys(int w, int d) const { return model().wallPairPhys(*this, w, d); }

void Scene::refreshPhys() {
    for (auto& k : contacts) k.phys = diskPairPhys(k.a, k.b);
    for (auto& k : wallContacts) k.phys = wallPairPhys(k.wall, k.disk);
    physDirty = false;
}

// ---------------------------------------------------------------- time step
double Scene::criticalDt() {
    grid.update(*this);
    if (physDirty) refreshPhys();
    return criticalStep().dt;
}

CriticalStep Scene::criticalStep() const {
    const std::size_t nb = bodies.size();
    BodyStiffness k(bodies);
    std::vector<double>& kr = k.kr;
    for (const auto& c : contacts) {
        const Vec2 pa(disks.x[c.a], disks.y[c.a]), pb(disks.x[c.b], disks.y[c.b]);
        Vec2 n = pb - pa;
        n = n * (1.0 / norm(n));
        const Vec2 point = pa + n * disks.r[c.a];
        k.add(disks.body[c.a], c.phys, point, n);
        k.add(disks.body[c.b], c.phys, point, n);
    }
    // Rolling springs (the model's beta; 0: none), kr = beta ks r_eff^2, r_eff = r for a wall.
    const double beta = model().contactRollingStiffness();
    for (const auto& c : wallContacts) {
        const Vec2 n = walls[c.wall].normal;
        const Vec2 point = Vec2(disks.x[c.disk], disks.y[c.disk]) - n * disks.r[c.disk];
        k.add(disks.body[c.disk], c.phys, point, n);
        if (beta > 0.0) kr[disks.body[c.disk]] += beta * c.phys.ks * disks.r[c.disk] * disks.r[c.disk];
    }
    if (beta > 0.0)
        for (const auto& c : contacts) {
            const double reff = disks.r[c.a] * disks.r[c.b] / (disks.r[c.a] + disks.r[c.b]);
            const double krr = beta * c.phys.ks * reff * reff;
            kr[disks.body[c.a]] += krr;
            kr[disks.body[c.b]] += krr;
        }
    model().addStiffness(*this, k);  // bonds
    CriticalStep c{std::numeric_limits<double>::infinity(), -1};
    auto keep = [&](double dt, std::size_t b) {
        if (dt < c.dt) c = CriticalStep{dt, int(b)};
    };
    for (std::size_t b = 0; b < nb; ++b) {
        double ktb = k.kt[b], krb = kr[b];
        if (ktb == 0.0) {
            // No potential contact yet: assume one contact with a body of its own material (the
            // step is checked again at every rebuild of the pair list).
            const Material& m = materials[disks.material[bodies.firstDisk[b]]];
            const FrictPhys p = model().materialPairPhys(m, m);
            const double R = bodies.boundRadius[b];
            ktb = std::max(p.kn, p.ks);
            krb = std::max(p.kn, p.ks) * R * R;
        }
        // Inertial mass and moment of inertia: density scaling lengthens the step by sqrt(f).
        if (!(bodies.blocked[b] & BlockX) || !(bodies.blocked[b] & BlockY))
            keep(std::sqrt(densityScaling_ * bodies.mass[b] / ktb), b);
        if (!(bodies.blocked[b] & BlockRot) && krb > 0.0) keep(std::sqrt(densityScaling_ * bodies.inertia[b] / krb), b);
    }
    return c;
}

void Scene::setDt(double dt) {
    requirePositive("dt", dt);
    const double dtc = criticalDt();
    if (dt > dtc)
        throw InputError("dt = " + str(dt) + " s: exceeds the critical time step " + str(dtc) +
                         " s (sqrt(m/k) over bodies and their contacts); allowed range is (0, " + str(dtc) + "]");
    dt_ = dt;
}

void Scene::checkDtAfterPairsChanged() {
    grid.update(*this);
    if (physDirty) refreshPhys();
    const CriticalStep c = criticalStep();
    if (autoDtSafety > 0.0) {
        dt_ = autoDtSafety * c.dt;
        return;
    }
    if (dt_ > c.dt) {
        const std::vector<int> body = c.body >= 0 ? std::vector<int>{c.body} : std::vector<int>{};
        throw StabilityError("time step dt = " + str(dt_) + " s exceeds the critical step " + str(c.dt) + " s at iteration " +
                                 str(iter) + " (contacts became stiffer or more numerous; the critical step is set by body " +
                                 str(c.body) + "); lower dt or add GlobalStiffnessTimeStepper",
                             iter, "time step", body, {});
    }
}

void Scene::setDensityScaling(double f) {
    requireRange("densityScaling", f, kMinDensityScaling, kMaxDensityScaling);
    densityScaling_ = f;
    physDirty = true;  // the critical step changed: dt is checked again before the next step
}

void Scene::setDtUnchecked(double dt) {
    requirePositive("dt", dt);
    dt_ = dt;
}

// ---------------------------------------------------------------- running
void Scene::step() {
    for (auto& e : engines)
        if (!e->dead) e->action(*this);
    time += dt_;
    ++iter;
}

void Scene::run(long n, const std::function<bool()>& interrupted) {
    if (n < 0) throw InputError("number of steps = " + str(n) + ": must be >= 0");
    for (long i = 0; i < n; ++i) {
        step();
        if (interrupted && (i & 255) == 255 && interrupted()) break;
    }
}

// ---------------------------------------------------------------- energy
double Scene::kineticEnergy() const {
    double e = 0.0;
    for (std::size_t b = 0; b < bodies.size(); ++b)
        e += 0.5 * bodies.mass[b] * (bodies.vx[b] * bodies.vx[b] + bodies.vy[b] * bodies.vy[b]) +
             0.5 * bodies.inertia[b] * bodies.omega[b] * bodies.omega[b];
    return densityScaling_ * e;  // with the inertial masses, the energy balance still closes
}

double Scene::elasticEnergy() const { return model().elasticEnergy(*this); }

}  // namespace rockfill
