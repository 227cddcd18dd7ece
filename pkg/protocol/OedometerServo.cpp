#include "OedometerServo.hpp"
#include <algorithm>
#include <cmath>
#include "../core/EngineRegistry.hpp"
#include "../core/Error.hpp"
#include "../core/Scene.hpp"

namespace rockfill {

namespace {
const EngineRegistration<OedometerServo> registration([](auto& io, auto& e) {
    io.pods(e.topWall, e.bottomWall, e.leftWall, e.rightWall, e.targetStress, e.maxVelocity, e.band, e.deadband,
            e.stepGain, e.active, e.lateral);
});
}  // namespace

void OedometerServo::check(const Scene& s) const {
    for (int w : {topWall, bottomWall, leftWall, rightWall}) s.checkWall(w);
    requireNonNegative("OedometerServo.targetStress", targetStress);
    requirePositive("OedometerServo.maxVelocity", maxVelocity);
    requireRange("OedometerServo.band", band, 1e-6, 10.0);
    requireRange("OedometerServo.deadband", deadband, 0.0, 1.0);
    requireRange("OedometerServo.stepGain", stepGain, 0.0, 1.0);
}

double OedometerServo::width(const Scene& s) const {
    return std::fabs(s.walls[rightWall].point.x - s.walls[leftWall].point.x);
}
double OedometerServo::topStress(const Scene& s) const { return s.walls[topWall].force.y / width(s); }
double OedometerServo::bottomStress(const Scene& s) const { return -s.walls[bottomWall].force.y / width(s); }
double OedometerServo::verticalStress(const Scene& s) const { return 0.5 * (topStress(s) + bottomStress(s)); }
double OedometerServo::height(const Scene& s) const {
    return std::fabs(s.walls[topWall].point.y - s.walls[bottomWall].point.y);
}
double OedometerServo::leftStress(const Scene& s) const { return -s.walls[leftWall].force.x / height(s); }
double OedometerServo::rightStress(const Scene& s) const { return s.walls[rightWall].force.x / height(s); }
double OedometerServo::lateralStress(const Scene& s) const { return 0.5 * (leftStress(s) + rightStress(s)); }

void OedometerServo::action(Scene& s) {
    check(s);
    const int moving[4] = {topWall, bottomWall, leftWall, rightWall};
    if (!active) {
        for (int w : moving) s.setWallVelocity(w, Vec2());
        return;
    }
    // Runs after the interaction loop: the wall forces are this step's. Proportional control:
    // full speed beyond `band` (a fraction of the target) of stress error, linear inside it.
    const double scale = band * std::max(targetStress, 1.0);
    double stiffness[4] = {0.0, 0.0, 0.0, 0.0};  // sum of kn of each moving wall's touching contacts
    if (stepGain > 0.0)
        for (const auto& k : s.wallContacts)
            if (k.touching)
                for (int i = 0; i < 4; ++i)
                    if (k.wall == moving[i]) stiffness[i] += k.phys.kn;
    auto speed = [&](int i, double stress, double length) {
        const double err = targetStress - stress;
        if (std::fabs(err) <= deadband * targetStress) return 0.0;  // close enough: let it settle
        const double v = maxVelocity * std::max(-1.0, std::min(1.0, err / scale));
        if (stepGain <= 0.0 || stiffness[i] <= 0.0) return v;
        const double limit = stepGain * std::fabs(err) * length / (stiffness[i] * s.dt());
        return std::max(-limit, std::min(limit, v));
    };
    s.setWallVelocity(topWall, Vec2(0.0, -speed(0, topStress(s), width(s))));
    s.setWallVelocity(bottomWall, Vec2(0.0, speed(1, bottomStress(s), width(s))));
    if (lateral) {
        s.setWallVelocity(leftWall, Vec2(speed(2, leftStress(s), height(s)), 0.0));
        s.setWallVelocity(rightWall, Vec2(-speed(3, rightStress(s), height(s)), 0.0));
    }
}

}  // namespace rockfill
