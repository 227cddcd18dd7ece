// Results do not depend on the number of OpenMP threads: the per-contact work writes only its
// own record and the per-body sums run in a fixed order, so the state is bit-identical.
#include <gtest/gtest.h>
#include <omp.h>
#include <vector>
#include "PackingFixture.hpp"

using namespace rockfill;
using namespace rockfill::test;

namespace {
std::vector<double> runWith(int threads) {
    omp_set_num_threads(threads);
    Scene s;
    packingInBox(s, 6400, 0.005, 0.2, frictMat(2000.0, 1e6, 1e6, 0.5), 3);
    s.setWallVelocity(3, Vec2(0.0, -0.1));
    standardEngines(s, 0.7, Vec2(0.0, -9.81));
    s.setDt(0.5 * s.criticalDt());
    s.run(300);
    std::vector<double> state = s.bodies.x;
    state.insert(state.end(), s.bodies.y.begin(), s.bodies.y.end());
    state.insert(state.end(), s.bodies.omega.begin(), s.bodies.omega.end());
    state.push_back(s.walls[3].force.y);
    return state;
}
}  // namespace

TEST(Threads, OneAndTwoThreadsBitIdentical) {
    const auto one = runWith(1);
    const auto two = runWith(2);
    ASSERT_EQ(one.size(), two.size());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < one.size(); ++i) differ += (one[i] != two[i]);
    EXPECT_EQ(differ, 0u);
    EXPECT_GT(std::fabs(one.back()), 0.0);  // the wall was loaded
    omp_set_num_threads(omp_get_num_procs());
}
