// The extension points of the core: engine classes register their checkpoint fields in their
// own files (EngineRegistry.hpp), and every scene gets the constitutive model pkg/dem registered
// (SceneModel.hpp). Both are static initializers: these tests fail if one is not linked in.
#include <gtest/gtest.h>
#include <stdexcept>
#include <string>
#include "SceneFixture.hpp"
#include "core/EngineRegistry.hpp"

using namespace rockfill;

TEST(EngineRegistry, EveryEngineOfTheLayersIsRegisteredOnce) {
    for (const std::string name : {"ForceResetter", "GridCollider", "GlobalStiffnessTimeStepper", "InteractionLoop",
                                   "NewtonIntegrator", "StabilityGuard", "OedometerServo"}) {
        const EngineClass* c = findEngineClass(name);
        ASSERT_NE(c, nullptr) << name;
        const auto e = c->make();
        EXPECT_EQ(e->className(), name);
        EXPECT_TRUE(c->is(*e));
        EngineClass again;
        again.name = name;
        EXPECT_THROW(registerEngineClass(again), std::logic_error) << name;
    }
    EXPECT_EQ(findEngineClass("PyRunner"), nullptr);  // its Python side cannot be saved
}

TEST(SceneModel, EverySceneHasTheBondedClumpModel) {
    Scene s;
    EXPECT_NO_THROW(test::model(s));
    Scene moved(std::move(s));
    EXPECT_NO_THROW(test::model(moved));
}
