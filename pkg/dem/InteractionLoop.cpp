#include "InteractionLoop.hpp"
#include <algorithm>
#include "../core/EngineRegistry.hpp"
#include "../core/Error.hpp"
#include "../core/Scene.hpp"
#include "BondedClumpModel.hpp"
#include "Effects.hpp"
#include "Ig2_Disk_Disk_ScGeom2D.hpp"
#include "Ig2_Wall_Disk_ScGeom2D.hpp"
#include "Law2_ScGeom2D_BondedClumpPhys_ParallelBond.hpp"
#include "Law2_ScGeom2D_FrictPhys_CundallStrack.hpp"

namespace rockfill {

namespace {
const EngineRegistration<InteractionLoop> registration([](auto& io, auto& e) {
    for (auto* list : {&e.geomFunctors, &e.physFunctors, &e.lawFunctors}) io.array(*list);
});
}  // namespace

const char* functorName(FunctorKind k) {
    switch (k) {
        case FunctorKind::Ig2_Disk_Disk_ScGeom2D: return "Ig2_Disk_Disk_ScGeom2D";
        case FunctorKind::Ig2_Wall_Disk_ScGeom2D: return "Ig2_Wall_Disk_ScGeom2D";
        case FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys: return "Ip2_FrictMat_FrictMat_FrictPhys";
        case FunctorKind::Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys:
            return "Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys";
        case FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack: return "Law2_ScGeom2D_FrictPhys_CundallStrack";
        case FunctorKind::Law2_ScGeom2D_BondedClumpPhys_ParallelBond: return "Law2_ScGeom2D_BondedClumpPhys_ParallelBond";
    }
    return "?";
}

bool InteractionLoop::has(const std::vector<FunctorKind>& v, FunctorKind k) const {
    return std::find(v.begin(), v.end(), k) != v.end();
}

void InteractionLoop::checkDispatch(const Scene& s) const {
    const bool anyDisk = s.disks.size() > 0;
    if (s.disks.size() > 1 && !has(geomFunctors, FunctorKind::Ig2_Disk_Disk_ScGeom2D))
        throw InputError("InteractionLoop: no Ig2 functor handles the pair (Disk, Disk); add Ig2_Disk_Disk_ScGeom2D()");
    if (!s.walls.empty() && anyDisk && !has(geomFunctors, FunctorKind::Ig2_Wall_Disk_ScGeom2D))
        throw InputError("InteractionLoop: no Ig2 functor handles the pair (Wall, Disk); add Ig2_Wall_Disk_ScGeom2D()");
    // As in YADE, a BondedClumpMat is a FrictMat too: FrictMat's Ip2 handles any pair with a
    // FrictMat side (walls, free disks); two BondedClumpMat disks need their own Ip2.
    bool frict = false, bonded = false;
    for (std::size_t d = 0; d < s.disks.size(); ++d) {
        const MaterialType t = s.materials[s.disks.material[d]].type;
        frict |= t == MaterialType::FrictMat;
        bonded |= t == MaterialType::BondedClumpMat;
    }
    for (const auto& w : s.walls) frict |= s.materials[w.material].type == MaterialType::FrictMat;
    if (anyDisk && frict && !has(physFunctors, FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys))
        throw InputError("InteractionLoop: no Ip2 functor handles the pair (FrictMat, FrictMat); add Ip2_FrictMat_FrictMat_FrictPhys()");
    if (bonded && !has(physFunctors, FunctorKind::Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys))
        throw InputError("InteractionLoop: no Ip2 functor handles the pair (BondedClumpMat, BondedClumpMat); "
                         "add Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys()");
    if (anyDisk && !has(lawFunctors, FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack))
        throw InputError("InteractionLoop: no Law2 functor handles (ScGeom2D, FrictPhys); add Law2_ScGeom2D_FrictPhys_CundallStrack()");
    if (!BondedClumpModel::of(s).bonds.empty() && !has(lawFunctors, FunctorKind::Law2_ScGeom2D_BondedClumpPhys_ParallelBond))
        throw InputError("InteractionLoop: no Law2 functor handles (ScGeom2D, BondedClumpPhys); "
                         "add Law2_ScGeom2D_BondedClumpPhys_ParallelBond()");
}

void InteractionLoop::action(Scene& s) {
    BondedClumpModel& model = BondedClumpModel::of(s);
    if (checkedBodies_ != s.bodies.size() || checkedWalls_ != s.walls.size() || checkedBonds_ != model.bonds.size()) {
        checkDispatch(s);
        checkedBodies_ = s.bodies.size();
        checkedWalls_ = s.walls.size();
        checkedBonds_ = model.bonds.size();
    }
    if (s.physDirty) {
        s.refreshPhys();
        s.checkDtAfterPairsChanged();
    }
    const bool rolling = model.effects.e5();
    if (s.trackEnergy)
        rolling ? contactForces<true, true>(s, model.effects) : contactForces<true, false>(s, model.effects);
    else
        rolling ? contactForces<false, true>(s, model.effects) : contactForces<false, false>(s, model.effects);
    if (!model.bonds.empty()) bondForces(s, model);
    sumBodyForces(s, model.bonds);
}

namespace {
// Velocity of body b's material point at p (members move with their clump).
inline Vec2 pointVelocity(const RigidBodyArrays& B, int b, Vec2 p) {
    return Vec2(B.vx[b], B.vy[b]) + crossW(B.omega[b], p - Vec2(B.x[b], B.y[b]));
}

// A pair found apart: its history goes with it.
template <class Contact>
inline void loseContact(Contact& k) {
    k.touching = 0;
    k.fn = k.fs = k.rolling = 0.0;
    k.un0 = 0.0;
    k.force = Vec2();
    k.slip = 0.0;
}

// A touching pair takes this step's force; returns the slip dissipation, to which rolling adds.
template <class Contact>
inline double keepContact(Contact& k, const ContactForce& f, Vec2 point) {
    k.touching = 1;
    k.fn = f.fn;
    k.fs = f.fs;
    k.point = point;
    k.force = f.onB;
    return f.slipDissipation;
}
}  // namespace

template <bool Energy, bool Rolling>
void InteractionLoop::contactForces(Scene& s, const EffectParams& effects) {
    const double dt = s.dt();
    const DiskArrays& D = s.disks;
    const RigidBodyArrays& B = s.bodies;
    const double eta = effects.rollingCoefficient, beta = effects.rollingStiffness;
    const long nc = long(s.contacts.size());
    DiskContact* C = s.contacts.data();

    // 1. Disk-disk contacts: each writes only its own record, so this is race-free.
#pragma omp parallel for schedule(static) if (nc > 1024)
    for (long c = 0; c < nc; ++c) {
        DiskContact& k = C[c];
        ScGeom2D g;
        // A pair whose reference overlap is negative (its stiffness lowered with its force kept)
        // touches until the gap reaches -un0, where its force has come down to zero.
        if (!Ig2_Disk_Disk_ScGeom2D::go(Vec2(D.x[k.a], D.y[k.a]), D.r[k.a], Vec2(D.x[k.b], D.y[k.b]), D.r[k.b], g,
                                        std::max(0.0, -k.un0))) {
            loseContact(k);
            continue;
        }
        const int ba = D.body[k.a], bb = D.body[k.b];
        const Vec2 rel = pointVelocity(B, bb, g.contactPoint) - pointVelocity(B, ba, g.contactPoint);
        const ContactForce f = Law2_ScGeom2D_FrictPhys_CundallStrack::go(g, k.phys, rel, k.fs, k.un0, dt);
        k.normal = g.normal;
        double slip = keepContact(k, f, g.contactPoint);
        if (Rolling) {
            const double reff = D.r[k.a] * D.r[k.b] / (D.r[k.a] + D.r[k.b]);
            k.rolling = rollingMoment(k.rolling, beta * k.phys.ks * reff * reff, eta * reff * f.fn,
                                      (B.omega[bb] - B.omega[ba]) * dt, slip);
        }
        if (Energy) k.slip = slip;
    }

    // 2. Wall-disk contacts.
    const long nw = long(s.wallContacts.size());
    WallContact* W = s.wallContacts.data();
#pragma omp parallel for schedule(static) if (nw > 1024)
    for (long c = 0; c < nw; ++c) {
        WallContact& k = W[c];
        const Wall& wall = s.walls[k.wall];
        ScGeom2D g;
        if (!Ig2_Wall_Disk_ScGeom2D::go(wall.point, wall.normal, Vec2(D.x[k.disk], D.y[k.disk]), D.r[k.disk], g,
                                        std::max(0.0, -k.un0))) {
            loseContact(k);
            continue;
        }
        const int b = D.body[k.disk];
        const Vec2 rel = pointVelocity(B, b, g.contactPoint) - wall.velocity;
        const ContactForce f = Law2_ScGeom2D_FrictPhys_CundallStrack::go(g, k.phys, rel, k.fs, k.un0, dt);
        double slip = keepContact(k, f, g.contactPoint);
        if (Rolling) {
            const double reff = D.r[k.disk];
            k.rolling = rollingMoment(k.rolling, beta * k.phys.ks * reff * reff, eta * reff * f.fn, B.omega[b] * dt, slip);
        }
        if (Energy) k.slip = slip;
    }

    if (Energy) {
        double slip = 0.0;
        for (long c = 0; c < nc; ++c) slip += C[c].slip;
        for (long c = 0; c < nw; ++c) slip += W[c].slip;
        s.energy.frictionDissipated += slip;
    }
}

// 3. Parallel bonds (in parallel with the contacts of the same pairs).
void InteractionLoop::bondForces(Scene& s, BondedClumpModel& model) {
    const double dt = s.dt();
    const DiskArrays& D = s.disks;
    const RigidBodyArrays& B = s.bodies;
    const long n = long(model.bonds.size());
    ParallelBond* K = model.bonds.list.data();
    const double f1 = waterWeakeningFactor(model.effects, model.suction());  // once per step, not per bond
    long broke = 0;
#pragma omp parallel for schedule(static) reduction(+ : broke) if (n > 1024)
    for (long i = 0; i < n; ++i) {
        ParallelBond& k = K[i];
        if (!k.intact) continue;
        ScGeom2D g;
        Ig2_Disk_Disk_ScGeom2D::always(Vec2(D.x[k.a], D.y[k.a]), D.r[k.a], Vec2(D.x[k.b], D.y[k.b]), D.r[k.b], g);
        const int ba = D.body[k.a], bb = D.body[k.b];
        const Vec2 rel = pointVelocity(B, bb, g.contactPoint) - pointVelocity(B, ba, g.contactPoint);
        k.point = g.contactPoint;
        const BondBreakMode mode = Law2_ScGeom2D_BondedClumpPhys_ParallelBond::go(
            k, g.normal, dot(rel, g.normal), dot(rel, g.tangent()), B.omega[bb] - B.omega[ba], dt,
            bondTensileStrength(k, f1), bondShearStrength(k, f1));
        if (mode != NotBroken) {
            k.intact = 0;
            k.brokeNow = mode;
            ++broke;
        }
    }
    if (broke) model.bonds.recordBreaks(s);
}

// 4. Per-body sums in a fixed order (CSR indices built with the pair and bond lists): the
//    result does not depend on the number of threads.
void InteractionLoop::sumBodyForces(Scene& s, const BondSet& bonds) {
    RigidBodyArrays& B = s.bodies;
    const DiskContact* C = s.contacts.data();
    const WallContact* W = s.wallContacts.data();
    const ParallelBond* K = bonds.list.data();
    const long nb = long(B.size());
    const int* start = s.bodyContactStart.data();
    const int* entry = s.bodyContactEntry.data();
    const bool withBonds = !bonds.empty();
    const int* bstart = withBonds ? bonds.bodyStart.data() : nullptr;
    const int* bentry = withBonds ? bonds.bodyEntry.data() : nullptr;
#pragma omp parallel for schedule(static) if (nb > 256)
    for (long b = 0; b < nb; ++b) {
        double fx = 0.0, fy = 0.0, tq = 0.0;
        const Vec2 centre(B.x[b], B.y[b]);
        for (int e = start[b]; e < start[b + 1]; ++e) {
            const int code = entry[e];
            Vec2 f, p;
            double m;
            if (code >= 0) {
                const DiskContact& k = C[code >> 1];
                if (!k.touching) continue;
                const double sign = (code & 1) ? 1.0 : -1.0;
                f = k.force * sign;
                m = k.rolling * sign;
                p = k.point;
            } else {
                const WallContact& k = W[-code - 1];
                if (!k.touching) continue;
                f = k.force;
                m = k.rolling;
                p = k.point;
            }
            fx += f.x;
            fy += f.y;
            tq += cross(p - centre, f) + m;
        }
        if (withBonds)
            for (int e = bstart[b]; e < bstart[b + 1]; ++e) {
                const ParallelBond& k = K[bentry[e] >> 1];
                if (!k.intact) continue;
                const double sign = (bentry[e] & 1) ? 1.0 : -1.0;
                const Vec2 f = k.force * sign;
                fx += f.x;
                fy += f.y;
                tq += cross(k.point - centre, f) + k.moment * sign;
            }
        B.fx[b] += fx;
        B.fy[b] += fy;
        B.torque[b] += tq;
    }

    // Walls receive the reaction (serial: walls are few, order fixed).
    const long nw = long(s.wallContacts.size());
    for (long c = 0; c < nw; ++c)
        if (W[c].touching) s.walls[W[c].wall].force -= W[c].force;
}

}  // namespace rockfill
