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

// Oedometer servo (docs/oedometer.md): the top and bottom walls move together, each at a speed
// limited to maxVelocity, driven by the error between the target vertical stress and the stress
// each wall measures from its contact forces (force per width x 1 m): v = maxVelocity *
// clamp(error / (band * target), -1, 1), and 0 within the deadband. A wall also never moves in
// one step more than stepGain x (error x length) / (sum of kn of its touching contacts): what
// would cancel that share of the error if only its own contacts deformed. Without that limit a
// wall at a low target stress, or with density scaling (a longer step), overshoots and the
// stress oscillates around the target without settling. Lateral walls stay fixed.
class OedometerServo : public Engine {
public:
    int topWall = -1, bottomWall = -1, leftWall = -1, rightWall = -1;
    double targetStress = 0.0;   // Pa, compression positive
    double maxVelocity = 0.01;   // m/s, per wall
    double band = 0.1;           // stress error (fraction of the target) below which speed is proportional
    double deadband = 0.0;       // stress error (fraction of the target) within which the walls stop
    double stepGain = 0.5;       // share of the error a wall's step may cancel through its contacts; 0: no limit
    bool active = true;
    bool lateral = false;        // lateral walls servo too (isotropic preparation); else they stay fixed
    void action(Scene& s) override;
    std::string className() const override { return "OedometerServo"; }
    double width(const Scene& s) const;
    double height(const Scene& s) const;
    double verticalStress(const Scene& s) const;
    double topStress(const Scene& s) const;
    double bottomStress(const Scene& s) const;
    double lateralStress(const Scene& s) const;
    double leftStress(const Scene& s) const;
    double rightStress(const Scene& s) const;
    void check(const Scene& s) const;
};

}  // namespace rockfill
