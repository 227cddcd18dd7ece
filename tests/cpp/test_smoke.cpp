#include <gtest/gtest.h>
#include "core/Scene.hpp"
TEST(Smoke, Builds) { rockfill::Scene s; EXPECT_EQ(s.bodies.size(), 0u); }
