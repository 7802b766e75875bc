// Engine::step_timings(): the phases of the steps (step_timings.hpp) against the
// wall clock around the steps, the neighbour list's own build count, the nesting
// of the force pass's parts, and a state unchanged by reading and resetting them.
#include "trackbed/granular/step_timings.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <random>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

// 2,744 spheres (above the engine's one-thread limit of 2,048, so `threads` parts)
// on a jittered lattice, moving fast enough to trigger rebuilds, above a floor plane.
Engine make_lattice(int threads) {
  EngineSettings s;
  s.threads = threads;
  const int n = 14;
  const double r = 0.01, pitch = 0.0198;
  Engine eng(s);
  Material m;
  m.restitution = 0.5;
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(r, m.density));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        ClumpInit init;
        init.position = Eigen::Vector3d((i + 0.5) * pitch, (j + 0.5) * pitch, 0.02 + k * pitch) +
                        1e-4 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.velocity = 0.5 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        eng.add_clump(t, init);
      }
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  return eng;
}

double seconds(std::chrono::steady_clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

}  // namespace

TEST(StepTimings, PhasesNestInsideTheStepsAndCountTheRebuilds) {
  Engine eng = make_lattice(2);
  eng.step(1);  // the first build (outside the half-skin test) and the parts
  eng.reset_step_timings();
  const std::int64_t builds0 = eng.neighbor_stats().builds;
  const auto t0 = std::chrono::steady_clock::now();
  eng.step(150);
  eng.step(50);
  const double wall = seconds(std::chrono::steady_clock::now() - t0);
  const StepTimings& st = eng.step_timings();
  EXPECT_EQ(st.steps, 200);
  // Every rebuild of the list came through the half-skin test of a step, and the
  // fast lattice rebuilds within 200 steps (a timer that never ran would read 0).
  EXPECT_EQ(st.builds, eng.neighbor_stats().builds - builds0);
  EXPECT_GT(st.builds, 0);
  ASSERT_EQ(st.pair_loop.size(), 2u);
  ASSERT_EQ(st.part_busy.size(), 2u);
  ASSERT_EQ(st.boundary_hooks.size(), 1u);
  ASSERT_EQ(st.boundary_contacts.size(), 1u);
  ASSERT_EQ(st.boundary_reactions.size(), 1u);
  // The phases are disjoint intervals inside the two step() calls.
  const double phases =
      st.integration + st.neighbor_builds + st.force_pass + StepTimings::total(st.boundary_hooks);
  EXPECT_LE(phases, wall);
  EXPECT_GT(st.integration, 0.0);
  EXPECT_GT(st.force_pass, 0.0);
  for (std::size_t t = 0; t < 2; ++t) {
    // A part's pair loop lies inside its busy time, which lies inside the passes.
    EXPECT_GT(st.pair_loop[t], 0.0);
    EXPECT_LE(st.pair_loop[t], st.part_busy[t]);
    EXPECT_LE(st.part_busy[t], st.force_pass);
  }
  // The floor's contacts are found and applied inside the parts and the pass.
  EXPECT_LE(st.boundary_contacts[0] + st.boundary_reactions[0],
            StepTimings::total(st.part_busy) + st.force_pass);
  eng.reset_step_timings();
  EXPECT_EQ(eng.step_timings().steps, 0);
  EXPECT_EQ(eng.step_timings().force_pass, 0.0);
}

TEST(StepTimings, ReadingAndResettingLeavesTheStateBitIdentical) {
  Engine a = make_lattice(2), b = make_lattice(2);
  a.step(60);
  a.step(60);
  b.step(60);
  ASSERT_EQ(b.step_timings().steps, 60);
  b.reset_step_timings();
  b.step(60);
  ASSERT_EQ(a.sphere_count(), b.sphere_count());
  EXPECT_EQ(std::memcmp(a.sphere_positions().data(), b.sphere_positions().data(),
                        a.sphere_count() * sizeof(Eigen::Vector3d)),
            0);
  EXPECT_EQ(a.energies().dissipated, b.energies().dissipated);
}
