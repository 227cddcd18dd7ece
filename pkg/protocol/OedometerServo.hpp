#pragma once
#include <string>
#include "../core/Engine.hpp"

namespace rockfill {

class Scene;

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
