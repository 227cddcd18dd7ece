// The oedometer servo's step limit (OedometerServo::stepGain): a wall never moves in one step
// more than stepGain x |stress error| x wall length / (sum of kn of its touching contacts), so a
// low target stress is reached without overshoot and the stress settles; without the limit the
// same servo overshoots at every step and the stress never settles. Also the range check of
// stepGain and that a checkpoint keeps it.
#include <gtest/gtest.h>
#include <cmath>
#include <memory>
#include <string>
#include "SceneFixture.hpp"
#include "core/Checkpoint.hpp"
#include "core/Error.hpp"
#include "protocol/OedometerServo.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
constexpr double kR = 0.01;          // disk radius, m
constexpr double kKn = 1e6;          // kn of the disk and the walls (N/m): 5e5 in series
constexpr double kTarget = 500.0;    // Pa: a low target (20 N on the 0.04 m wide top wall)
constexpr double kBand = 0.1, kDeadband = 0.01;
constexpr double kLoopGain = 5.0;    // a proportional step cancels 5 x the error: unstable

// One disk resting on the bottom wall, in a box 4r wide whose top wall starts a few steps of
// travel above it; top and bottom walls servoed to kTarget, at a maxVelocity that makes the
// proportional control unstable (kLoopGain). Walls: left, right, bottom, top.
struct DiskUnderServo {
    Scene s;
    std::shared_ptr<OedometerServo> servo = std::make_shared<OedometerServo>();
    double width = 4.0 * kR;
    explicit DiskUnderServo(double stepGain) {
        const int mat = s.addMaterial(frictMat(2000.0, kKn, kKn, 0.5));
        s.addWall(Vec2(-2.0 * kR, 0.0), Vec2(1.0, 0.0), mat);
        s.addWall(Vec2(2.0 * kR, 0.0), Vec2(-1.0, 0.0), mat);
        s.addWall(Vec2(0.0, 0.0), Vec2(0.0, 1.0), mat);
        s.addWall(Vec2(0.0, 2.0 * kR + 3.3e-5), Vec2(0.0, -1.0), mat);
        s.addDisk(Vec2(0.0, kR), kR, mat);
        auto newton = standardEngines(s, 0.3);
        servo->leftWall = 0, servo->rightWall = 1, servo->bottomWall = 2, servo->topWall = 3;
        servo->targetStress = kTarget;
        servo->band = kBand;
        servo->deadband = kDeadband;
        servo->stepGain = stepGain;
        s.engines = {s.engines[0], s.engines[1], s.engines[2], servo, newton};  // after the forces, before Newton
        s.setDt(0.5 * s.criticalDt());
        // Full speed moves a wall kLoopGain x band x (the target's overlap) in one step.
        const double kn = kKn / 2.0;
        servo->maxVelocity = kLoopGain * kBand * kTarget * width / (kn * s.dt());
    }
    // Sum of kn of the touching contacts of wall w (what the servo reads this step).
    double wallStiffness(int w) const {
        double k = 0.0;
        for (const auto& c : s.wallContacts)
            if (c.wall == w && c.touching) k += c.phys.kn;
        return k;
    }
};

struct Trace {
    int signChanges = 0;       // of the top wall's stress error, over the run
    long lastOutside = -1;     // last step whose error was outside the deadband
    int limited = 0;           // steps where the top wall moved by its limit (below full speed)
    double worst = 0.0;        // max over steps of |displacement| / limit, both walls
};

// Runs the cell step by step. With stepGain > 0 every step of each wall is checked against its
// limit; `worst` compares the steps with the limit of stepGain (0.5 where the servo has none).
Trace run(DiskUnderServo& c, long steps) {
    Scene& s = c.s;
    const double gain = c.servo->stepGain > 0.0 ? c.servo->stepGain : 0.5;
    Trace t;
    double lastErr = 0.0;
    for (long i = 0; i < steps; ++i) {
        const double yTop = s.walls[3].point.y, yBottom = s.walls[2].point.y;
        s.step();
        // The forces and contacts are this step's: the servo read them before Newton moved the walls.
        const double errs[2] = {kTarget - c.servo->topStress(s), kTarget - c.servo->bottomStress(s)};
        const double moved[2] = {std::fabs(s.walls[3].point.y - yTop), std::fabs(s.walls[2].point.y - yBottom)};
        const double k[2] = {c.wallStiffness(3), c.wallStiffness(2)};
        for (int w = 0; w < 2; ++w) {
            if (k[w] <= 0.0) continue;  // not touching: no limit
            const double limit = gain * std::fabs(errs[w]) * c.width / k[w];
            if (c.servo->stepGain > 0.0) {
                EXPECT_LE(moved[w], limit * (1.0 + 1e-9)) << "step " << i << (w ? ": bottom" : ": top") << " wall";
                if (w == 0 && moved[w] >= limit * (1.0 - 1e-9) && moved[w] < c.servo->maxVelocity * s.dt() * (1.0 - 1e-6))
                    ++t.limited;
            }
            if (limit > 0.0) t.worst = std::max(t.worst, moved[w] / limit);
        }
        // Sign changes of the error outside the deadband: overshoots (inside it the resting
        // disk's vibration flips the sign of an error the servo ignores).
        const double e = errs[0];
        if (std::fabs(e) > kDeadband * kTarget) {
            t.lastOutside = i;
            if (lastErr != 0.0 && (e > 0.0) != (lastErr > 0.0)) ++t.signChanges;
            lastErr = e;
        }
    }
    return t;
}
}  // namespace

TEST(ServoStepLimit, LowTargetReachedWithoutOvershootAndSettles) {
    DiskUnderServo c(0.5);
    const Trace t = run(c, 4000);
    EXPECT_GT(t.limited, 3);          // the limit acted (else the check above proves nothing)
    EXPECT_LE(t.signChanges, 2);       // at most the first contact's overshoot
    EXPECT_LT(t.lastOutside, 500);     // settled early, within the deadband ...
    EXPECT_LE(std::fabs(kTarget - c.servo->topStress(c.s)), kDeadband * kTarget);  // ... and still there
}

TEST(ServoStepLimit, WithoutTheLimitTheSameServoOvershootsRepeatedly) {
    DiskUnderServo c(0.0);
    const Trace t = run(c, 4000);
    EXPECT_GT(t.signChanges, 100);
    EXPECT_GT(t.lastOutside, 3900);   // still outside the deadband at the end
    EXPECT_GT(t.worst, 1.5);          // steps far beyond what the limit would have allowed
}

TEST(ServoStepLimit, StepGainOutsideZeroToOneRefused) {
    for (const double g : {-0.1, 1.5, std::nan(""), HUGE_VAL}) {
        DiskUnderServo c(0.5);
        c.servo->stepGain = g;
        try {
            c.s.step();  // the servo checks its settings when it acts
            ADD_FAILURE() << "stepGain = " << g << " accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("OedometerServo.stepGain"), std::string::npos) << e.what();
        }
    }
    for (const double g : {0.0, 1.0}) {  // the ends of the range
        DiskUnderServo c(g);
        EXPECT_NO_THROW(c.s.run(10)) << "stepGain = " << g;
    }
}

// A checkpoint carries stepGain: restored into a scene whose servo has another value (the
// caller's engines) or into a bare scene (engines recreated), the servo gets the saved one, and
// the run continues bit-identically.
TEST(ServoStepLimit, CheckpointKeepsStepGain) {
    DiskUnderServo ref(0.3);
    ref.s.run(5);  // mid-approach: the limit acts in the next steps
    const std::string mid = Checkpoint::bytes(ref.s);
    ref.s.run(200);

    DiskUnderServo again(0.5);
    Checkpoint::restoreBytes(again.s, mid, "memory", EngineRestore::MatchExisting);
    EXPECT_EQ(again.servo->stepGain, 0.3);
    again.s.run(200);
    EXPECT_TRUE(Checkpoint::bytes(again.s) == Checkpoint::bytes(ref.s)) << "the continued runs differ";

    Scene bare;
    Checkpoint::restoreBytes(bare, mid, "memory", EngineRestore::Recreate);
    std::shared_ptr<OedometerServo> servo;
    for (const auto& e : bare.engines)
        if (auto o = std::dynamic_pointer_cast<OedometerServo>(e)) servo = o;
    ASSERT_TRUE(servo);
    EXPECT_EQ(servo->stepGain, 0.3);
    bare.run(200);
    EXPECT_TRUE(Checkpoint::bytes(bare) == Checkpoint::bytes(ref.s)) << "the recreated run differs";
}
