// Engine state exchange (clump_motion.hpp): a running bed copied into a fresh engine
// (exact clump states, clock, contact histories) moves on as the original does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

ClumpTemplate two_sphere(double r, double density) {
  const double ms = 4.0 / 3.0 * 3.141592653589793 * r * r * r * density;
  const double d = 0.7 * r;  // centres at +-d on x
  const double ia = 2 * 0.4 * ms * r * r, ib = ia + 2 * ms * d * d;
  return ClumpTemplate::from_principal({Eigen::Vector3d(d, 0, 0), Eigen::Vector3d(-d, 0, 0)},
                                       {r, r}, 2 * ms, Eigen::Vector3d(ia, ib, ib));
}

// 48 dumbbells dropped into a box of plane walls; `with_clumps` false: only the set-up.
void build(Engine& e, bool with_clumps = true) {
  Material m;
  m.youngs_modulus = 5e6;
  m.friction = 0.5;
  m.restitution = 0.4;
  e.add_material(m);
  const int t = e.add_template(two_sphere(0.01, m.density));
  if (with_clumps) {
    std::mt19937_64 rng(3);
    auto u = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0; };
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 4; ++k) {
          ClumpInit init;
          init.position = Eigen::Vector3d(0.03 * i + 0.02, 0.03 * j + 0.02, 0.028 * k + 0.015);
          init.orientation = Eigen::Quaterniond(u(), u(), u(), u()).normalized();
          init.velocity = 0.3 * Eigen::Vector3d(u(), u(), u());
          e.add_clump(t, init);
        }
  }
  e.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  e.add_boundary(
      std::make_shared<PlaneWall>("x0", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0));
  e.add_boundary(
      std::make_shared<PlaneWall>("x1", Eigen::Vector3d(0.13, 0, 0), -Eigen::Vector3d::UnitX(), 0));
}

// A copy of `a` (same set-up, clumps in the same order) with its exact state, clock
// and, if `histories`, its contact histories.
std::unique_ptr<Engine> copy_of(const Engine& a, bool histories) {
  EngineSettings s = a.settings();
  s.time_step = a.time_step();
  s.skin = a.neighbor_stats().skin;
  auto b = std::make_unique<Engine>(s);
  build(*b, false);
  for (std::size_t c = 0; c < a.clump_count(); ++c) {
    const ClumpState st = a.clump_state(static_cast<int>(c));
    const int k = b->add_clump(st.template_id,
                               {st.position, st.orientation, st.velocity, st.angular_velocity});
    b->set_clump_motion(k, a.clump_motion(static_cast<int>(c)));
  }
  b->set_clock(a.time(), a.step_count());
  if (histories) b->set_contact_histories(a.pair_histories(), a.boundary_histories());
  return b;
}

double max_distance(const Engine& a, const Engine& b) {
  double d = 0.0;
  for (std::size_t c = 0; c < a.clump_count(); ++c)
    d = std::max(d, (a.clump_positions()[c] - b.clump_positions()[c]).norm());
  return d;
}

}  // namespace

// After 1000 steps (0.2 s: clumps resting on the floor and on each other, shear springs loaded)
// the bed is copied and both run 300 more. They may differ only by the summation order
// of each sphere's contact forces (the copy's neighbour lists are built at the copy,
// the original's earlier): to 1e-12 m. Without the histories the copy's shear springs
// restart at zero, and the beds part by more than 1e-6 m (measured: 1 mm; checked, so
// that the first bound is not met by a copy that ignores the histories).
TEST(EngineExchange, CopyIntoAFreshEngineMovesOnAsTheOriginal) {
  EngineSettings s;
  s.threads = 1;
  Engine a(s), ref(s);
  build(a);
  build(ref);
  a.step(1000);
  ref.step(1000);
  ASSERT_GT(a.pair_histories().size(), 20u);
  ASSERT_GT(a.boundary_histories().size(), 10u);
  auto b = copy_of(a, true);
  auto lost = copy_of(a, false);
  EXPECT_EQ(max_distance(a, *b), 0.0);
  EXPECT_EQ(b->time(), a.time());
  EXPECT_EQ(b->step_count(), a.step_count());
  a.step(300);
  b->step(300);
  lost->step(300);
  std::printf(
      "[ copy     ] %zu pair and %zu wall contacts copied; after 300 steps the copy is "
      "%.2e m from the original, the copy without histories %.2e m\n",
      a.pair_histories().size(), a.boundary_histories().size(), max_distance(a, *b),
      max_distance(a, *lost));
  EXPECT_EQ(b->time(), a.time());
  EXPECT_LT(max_distance(a, *b), 1e-12);
  EXPECT_GT(max_distance(a, *lost), 1e-6);
  // The original is unaffected by being read.
  ref.step(300);
  EXPECT_EQ(max_distance(a, ref), 0.0);
}

TEST(EngineExchange, SetContactHistoriesRefusesAPairThatIsNotListed) {
  EngineSettings s;
  s.threads = 1;
  Engine a(s);
  build(a);
  a.step(1);
  PairContactHistory far;
  far.sphere_a = 0;
  far.sphere_b = static_cast<std::int32_t>(a.sphere_count()) - 1;  // across the box
  const PairContactHistory pairs[] = {far};
  EXPECT_THROW(a.set_contact_histories(pairs, {}), std::invalid_argument);
  PairContactHistory bad;
  bad.sphere_a = 3;
  bad.sphere_b = 3;
  const PairContactHistory pairs2[] = {bad};
  EXPECT_THROW(a.set_contact_histories(pairs2, {}), std::invalid_argument);
  EXPECT_THROW((void)a.clump_motion(-1), std::invalid_argument);
}
