// The engines that need no physics of their own: force reset, collider, time stepper.
#pragma once
#include "Engine.hpp"
#include "Scene.hpp"

namespace rockfill {

// Zeroes the generalized forces of bodies and walls (YADE's ForceResetter).
class ForceResetter : public Engine {
public:
    void action(Scene& s) override;
    std::string className() const override { return "ForceResetter"; }
};

// Keeps the potential-contact lists current (VerletGrid). After each rebuild the time step is
// checked against the critical one (Scene::checkDtAfterPairsChanged).
class GridCollider : public Engine {
public:
    double verletDist = -0.5;
    void action(Scene& s) override;
    std::string className() const override { return "GridCollider"; }
};

// Sets dt = safety * criticalDt every `interval` steps and whenever the pair list changes
// (YADE's GlobalStiffnessTimeStepper).
class GlobalStiffnessTimeStepper : public Engine {
public:
    double safety = 0.8;
    long interval = 100;
    void action(Scene& s) override;
    std::string className() const override { return "GlobalStiffnessTimeStepper"; }
};

}  // namespace rockfill
