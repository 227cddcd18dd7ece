// Small helpers shared by the C++ tests: a scene with the standard engine list.
#pragma once
#include <memory>
#include "core/Engines.hpp"
#include "core/Scene.hpp"
#include "dem/BondedClumpModel.hpp"
#include "dem/InteractionLoop.hpp"
#include "dem/NewtonIntegrator.hpp"

namespace rockfill::test {

// The scene's constitutive model: bonds, suction, effects.
inline BondedClumpModel& model(Scene& s) { return BondedClumpModel::of(s); }
inline const BondedClumpModel& model(const Scene& s) { return BondedClumpModel::of(s); }

inline std::shared_ptr<NewtonIntegrator> standardEngines(Scene& s, double damping, Vec2 gravity = Vec2()) {
    auto loop = std::make_shared<InteractionLoop>();
    loop->geomFunctors = {FunctorKind::Ig2_Disk_Disk_ScGeom2D, FunctorKind::Ig2_Wall_Disk_ScGeom2D};
    loop->physFunctors = {FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys};
    loop->lawFunctors = {FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack};
    auto newton = std::make_shared<NewtonIntegrator>();
    newton->damping = damping;
    newton->gravity = gravity;
    s.engines = {std::make_shared<ForceResetter>(), std::make_shared<GridCollider>(), loop, newton};
    return newton;
}

inline Material frictMat(double density, double kn, double ks, double mu) {
    Material m;
    m.density = density;
    m.kn = kn;
    m.ks = ks;
    m.mu = mu;
    return m;
}

}  // namespace rockfill::test
