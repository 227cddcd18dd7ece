#include "InteractionLoop.hpp"
#include <algorithm>
#include "../core/Error.hpp"
#include "../core/Scene.hpp"
#include "Ig2_Disk_Disk_ScGeom2D.hpp"
#include "Ig2_Wall_Disk_ScGeom2D.hpp"
#include "Law2_ScGeom2D_FrictPhys_CundallStrack.hpp"

namespace rockfill {

const char* functorName(FunctorKind k) {
    switch (k) {
        case FunctorKind::Ig2_Disk_Disk_ScGeom2D: return "Ig2_Disk_Disk_ScGeom2D";
        case FunctorKind::Ig2_Wall_Disk_ScGeom2D: return "Ig2_Wall_Disk_ScGeom2D";
        case FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys: return "Ip2_FrictMat_FrictMat_FrictPhys";
        case FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack: return "Law2_ScGeom2D_FrictPhys_CundallStrack";
    }
    return "?";
}

bool InteractionLoop::has(const std::vector<FunctorKind>& v, FunctorKind k) const {
    return std::find(v.begin(), v.end(), k) != v.end();
}

void InteractionLoop::checkDispatch(const Scene& s) const {
    if (s.disks.size() > 1 && !has(geomFunctors, FunctorKind::Ig2_Disk_Disk_ScGeom2D))
        throw InputError("InteractionLoop: no Ig2 functor handles the pair (Disk, Disk); add Ig2_Disk_Disk_ScGeom2D()");
    if (!s.walls.empty() && s.disks.size() > 0 && !has(geomFunctors, FunctorKind::Ig2_Wall_Disk_ScGeom2D))
        throw InputError("InteractionLoop: no Ig2 functor handles the pair (Wall, Disk); add Ig2_Wall_Disk_ScGeom2D()");
    // Every material in the scene is a FrictMat for now; the pair (FrictMat, FrictMat) needs
    // its Ip2, and the FrictPhys it makes needs its Law2.
    if (s.disks.size() > 0 && !has(physFunctors, FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys))
        throw InputError("InteractionLoop: no Ip2 functor handles the pair (FrictMat, FrictMat); add Ip2_FrictMat_FrictMat_FrictPhys()");
    if (s.disks.size() > 0 && !has(lawFunctors, FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack))
        throw InputError("InteractionLoop: no Law2 functor handles (ScGeom2D, FrictPhys); add Law2_ScGeom2D_FrictPhys_CundallStrack()");
}

void InteractionLoop::action(Scene& s) {
    if (checkedBodies_ != s.bodies.size() || checkedWalls_ != s.walls.size()) {
        checkDispatch(s);
        checkedBodies_ = s.bodies.size();
        checkedWalls_ = s.walls.size();
    }
    if (s.physDirty) {
        s.refreshPhys();
        s.checkDtAfterPairsChanged();
    }
    if (s.trackEnergy)
        computeForces<true>(s);
    else
        computeForces<false>(s);
}

template <bool Energy>
void InteractionLoop::computeForces(Scene& s) {
    const double dt = s.dt();
    const DiskArrays& D = s.disks;
    RigidBodyArrays& B = s.bodies;
    const long nc = long(s.contacts.size());
    DiskContact* C = s.contacts.data();

    // Velocity of body b's material point at p (members move with their clump).
    auto pointVel = [&](int b, Vec2 p) {
        return Vec2(B.vx[b], B.vy[b]) + crossW(B.omega[b], p - Vec2(B.x[b], B.y[b]));
    };

    // 1. Disk-disk contacts: each writes only its own record, so this is race-free.
#pragma omp parallel for schedule(static) if (nc > 1024)
    for (long c = 0; c < nc; ++c) {
        DiskContact& k = C[c];
        ScGeom2D g;
        if (!Ig2_Disk_Disk_ScGeom2D::go(Vec2(D.x[k.a], D.y[k.a]), D.r[k.a], Vec2(D.x[k.b], D.y[k.b]), D.r[k.b], g)) {
            k.touching = 0;
            k.fn = k.fs = 0.0;  // contact lost: the shear history goes with it
            k.force = Vec2();
            k.slip = 0.0;
            continue;
        }
        const int ba = D.body[k.a], bb = D.body[k.b];
        const Vec2 rel = pointVel(bb, g.contactPoint) - pointVel(ba, g.contactPoint);
        const ContactForce f = Law2_ScGeom2D_FrictPhys_CundallStrack::go(g, k.phys, rel, k.fs, dt);
        k.touching = 1;
        k.fn = f.fn;
        k.fs = f.fs;
        k.normal = g.normal;
        k.point = g.contactPoint;
        k.force = f.onB;
        if (Energy) k.slip = f.slipDissipation;
    }

    // 2. Wall-disk contacts.
    const long nw = long(s.wallContacts.size());
    WallContact* W = s.wallContacts.data();
#pragma omp parallel for schedule(static) if (nw > 1024)
    for (long c = 0; c < nw; ++c) {
        WallContact& k = W[c];
        const Wall& wall = s.walls[k.wall];
        ScGeom2D g;
        if (!Ig2_Wall_Disk_ScGeom2D::go(wall.point, wall.normal, Vec2(D.x[k.disk], D.y[k.disk]), D.r[k.disk], g)) {
            k.touching = 0;
            k.fn = k.fs = 0.0;
            k.force = Vec2();
            k.slip = 0.0;
            continue;
        }
        const int b = D.body[k.disk];
        const Vec2 rel = pointVel(b, g.contactPoint) - wall.velocity;
        const ContactForce f = Law2_ScGeom2D_FrictPhys_CundallStrack::go(g, k.phys, rel, k.fs, dt);
        k.touching = 1;
        k.fn = f.fn;
        k.fs = f.fs;
        k.point = g.contactPoint;
        k.force = f.onB;
        if (Energy) k.slip = f.slipDissipation;
    }

    // 3. Per-body sums in a fixed order (CSR built by the collider): the result does not depend
    //    on the number of threads.
    const long nb = long(B.size());
    const int* start = s.bodyContactStart.data();
    const int* entry = s.bodyContactEntry.data();
#pragma omp parallel for schedule(static) if (nb > 256)
    for (long b = 0; b < nb; ++b) {
        double fx = 0.0, fy = 0.0, tq = 0.0;
        const Vec2 centre(B.x[b], B.y[b]);
        for (int e = start[b]; e < start[b + 1]; ++e) {
            const int code = entry[e];
            Vec2 f, p;
            if (code >= 0) {
                const DiskContact& k = C[code >> 1];
                if (!k.touching) continue;
                f = (code & 1) ? k.force : k.force * -1.0;
                p = k.point;
            } else {
                const WallContact& k = W[-code - 1];
                if (!k.touching) continue;
                f = k.force;
                p = k.point;
            }
            fx += f.x;
            fy += f.y;
            tq += cross(p - centre, f);
        }
        B.fx[b] += fx;
        B.fy[b] += fy;
        B.torque[b] += tq;
    }

    // 4. Walls receive the reaction (serial: walls are few, order fixed).
    for (long c = 0; c < nw; ++c)
        if (W[c].touching) s.walls[W[c].wall].force -= W[c].force;

    if (Energy) {
        double slip = 0.0;
        for (long c = 0; c < nc; ++c) slip += C[c].slip;
        for (long c = 0; c < nw; ++c) slip += W[c].slip;
        s.energy.frictionDissipated += slip;
    }
}

}  // namespace rockfill
