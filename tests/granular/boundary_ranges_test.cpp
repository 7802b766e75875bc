// Boundaries that work by sphere range (Boundary::finds_contacts_by_range): the
// engine runs their narrow phase and reactions inside its parallel force pass, one
// call per thread part. These tests hold that path to the serial one.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <random>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

namespace {

using namespace trackbed::granular;

// Forwards every call to `inner` but keeps the default finds_contacts_by_range()
// (false): the engine takes the serial narrow phase and serial reactions for it.
class SerialOnly final : public Boundary {
 public:
  explicit SerialOnly(std::shared_ptr<Boundary> inner) : inner_(std::move(inner)) {}
  [[nodiscard]] std::string name() const override { return inner_->name(); }
  [[nodiscard]] int material() const override { return inner_->material(); }
  void begin_step(double time, double dt) override { inner_->begin_step(time, dt); }
  void find_contacts(const SphereView& s, double range,
                     std::vector<BoundaryContact>& out) override {
    inner_->find_contacts(s, range, out);
  }
  void apply_contact_forces(std::span<const BoundaryContact> c,
                            std::span<const Eigen::Vector3d> f) override {
    inner_->apply_contact_forces(c, f);
  }
  void end_step(double time, double dt) override { inner_->end_step(time, dt); }
  [[nodiscard]] Eigen::Vector3d force() const override { return inner_->force(); }
  [[nodiscard]] Eigen::Vector3d moment() const override { return inner_->moment(); }

 private:
  std::shared_ptr<Boundary> inner_;
};

bool bit_equal(std::span<const Eigen::Vector3d> a, std::span<const Eigen::Vector3d> b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), a.size() * sizeof(Eigen::Vector3d)) == 0;
}

constexpr int kN = 14;             // lattice edge: 2,744 spheres (> 2,048: the pass is split)
constexpr double kR = 0.01;        // sphere radius [m]
constexpr double kPitch = 0.0198;  // lattice pitch [m]: neighbours overlap by 0.2 mm

// A slightly overlapping lattice in random motion drifting to -x, no gravity, between a floor, a
// side plane x = 0 (touched by spheres of every layer, so by both thread parts: the
// parts split the spheres by layer) and a rigid box that moves in from x = max.
// `serial` wraps each wall in SerialOnly.
Engine make_walled_lattice(bool serial, int threads = 2, bool planes = true,
                           double pusher_gap = 0.0, double pusher_speed = 0.2) {
  EngineSettings s;
  s.threads = threads;
  s.gravity.setZero();
  Engine eng(s);
  Material m;
  m.restitution = 0.5;
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(kR, m.density));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < kN; ++k)
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i) {
        ClumpInit init;
        init.position = Eigen::Vector3d((i + 0.5) * kPitch, (j + 0.5) * kPitch, 0.1 + k * kPitch) +
                        1e-4 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        // Random motion plus a drift onto the side plane, which keeps it loaded.
        init.velocity =
            0.05 * Eigen::Vector3d(u(rng), u(rng), u(rng)) - 0.05 * Eigen::Vector3d::UnitX();
        eng.add_clump(t, init);
      }
  const double x_max = kN * kPitch;
  std::vector<std::shared_ptr<Boundary>> walls;
  if (planes) {
    walls.push_back(std::make_shared<PlaneWall>("floor", Eigen::Vector3d(0, 0, 0.1 - kR + 5e-5),
                                                Eigen::Vector3d::UnitZ(), 0));
    walls.push_back(std::make_shared<PlaneWall>("side", Eigen::Vector3d(5e-5, 0, 0),
                                                Eigen::Vector3d::UnitX(), 0));
  }
  TriangleMesh box;
  box.add_box(Eigen::Vector3d(0.0, -0.1, 0.0), Eigen::Vector3d(0.1, 0.5, 0.5));
  auto pusher = std::make_shared<RigidWall>("pusher", box, 0);
  pusher->set_prescribed_motion([x0 = x_max + pusher_gap, pusher_speed](double time) {
    RigidPose p;
    p.velocity = Eigen::Vector3d(-pusher_speed, 0.0, 0.0);
    p.position = Eigen::Vector3d(x0 - pusher_speed * time, 0.0, 0.0);
    return p;
  });
  walls.push_back(pusher);
  for (auto& w : walls)
    eng.add_boundary(serial ? std::static_pointer_cast<Boundary>(std::make_shared<SerialOnly>(w))
                            : w);
  return eng;
}

// Contacts with boundary b of the spheres [first, last).
std::size_t boundary_contacts(const Engine& e, int b, std::int32_t first, std::int32_t last) {
  std::size_t c = 0;
  for (const auto& r : e.contacts())
    c += r.boundary == b && r.sphere_a >= first && r.sphere_a < last ? 1 : 0;
  return c;
}

}  // namespace

// The same contacts, forces and histories by range as in the serial narrow phase: the
// sphere trajectories are bit-identical (each sphere sums the same forces in the same
// order), and the walls' reactions agree to rounding (parts are summed first).
TEST(BoundaryRanges, ThreadPartsGiveTheSerialNarrowPhasesTrajectories) {
  Engine a = make_walled_lattice(false);
  Engine b = make_walled_lattice(true);
  for (int round = 0; round < 6; ++round) {
    a.step(50);
    b.step(50);
    ASSERT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions())) << "after round " << round;
    ASSERT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities())) << "after round " << round;
    ASSERT_TRUE(bit_equal(a.sphere_velocities(), b.sphere_velocities())) << "round " << round;
    for (int w = 0; w < 3; ++w) {
      const Eigen::Vector3d fa = a.boundary(w).force(), fb = b.boundary(w).force();
      EXPECT_LE((fa - fb).norm(), 1e-12 * fb.norm()) << a.boundary(w).name() << " round " << round;
      EXPECT_LE((a.boundary(w).moment() - b.boundary(w).moment()).norm(),
                1e-12 * b.boundary(w).moment().norm() + 1e-15)
          << a.boundary(w).name();
      // The reaction is the sum of the contact forces on the wall.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (const auto& r : a.contacts())
        if (r.boundary == w) sum -= r.force;
      EXPECT_LE((sum - fa).norm(), 1e-12 * fa.norm()) << a.boundary(w).name();
    }
  }
  // The side plane touches spheres of the lower and the upper layers (both parts; the
  // parts split the spheres near the middle index), the box has come in.
  const auto half = static_cast<std::int32_t>(a.sphere_count() / 2), all = 2 * half;
  EXPECT_GT(boundary_contacts(a, 1, 0, half), 20u);
  EXPECT_GT(boundary_contacts(a, 1, half, all), 20u);
  EXPECT_GT(boundary_contacts(a, 2, 0, all), 50u);
  EXPECT_GT(a.boundary(2).force().norm(), 0.0);
}

// Two parts (each wall's contacts split between the threads, the tangential histories
// matched across the split) against one part: the same forces summed in another order,
// so the trajectories agree to rounding; a history lost or doubled at the split would
// give differences of the order of the tangential forces.
TEST(BoundaryRanges, TwoPartsAgreeWithOnePartToRounding) {
  Engine a = make_walled_lattice(false, 2);
  Engine c = make_walled_lattice(false, 1);
  a.step(150);
  c.step(150);
  double dv = 0.0, vmax = 0.0;
  for (std::size_t k = 0; k < a.clump_count(); ++k) {
    dv = std::max(dv, (a.clump_velocities()[k] - c.clump_velocities()[k]).norm());
    vmax = std::max(vmax, c.clump_velocities()[k].norm());
  }
  EXPECT_LT(dv, 1e-9 * vmax) << "max velocity " << vmax;
  ASSERT_EQ(a.contacts().size(), c.contacts().size());
  for (int w = 0; w < 3; ++w)
    EXPECT_LE((a.boundary(w).force() - c.boundary(w).force()).norm(),
              1e-9 * c.boundary(w).force().norm())
        << a.boundary(w).name();
}

// A continuation from a saved state (whose boundary contacts load as one part over all
// spheres) matches the uninterrupted run bit for bit: the history merge walks any split.
TEST(BoundaryRanges, ContinuationFromASavedStateIsBitIdentical) {
  Engine a = make_walled_lattice(false);
  a.step(120);
  std::stringstream state;
  a.save(state);
  a.step(120);
  Engine b = make_walled_lattice(false);
  b.load(state);
  b.step(120);
  EXPECT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions()));
  EXPECT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities()));
  EXPECT_EQ(a.contacts().size(), b.contacts().size());
}

// Saved before the first boundary contact: the parts, balanced without boundary
// contacts, are balanced again at the first pass that has some, in the continuation
// as in the saving run (the state says they still wait for it).
TEST(BoundaryRanges, ContinuationSavedBeforeTheFirstBoundaryContactIsBitIdentical) {
  // The box far away; a floor rising from 1 mm below the bottom layer, whose first
  // contacts all lie in part 0 (the parts split the spheres by layer), so that the
  // balance with them moves the cut.
  auto make = [] {
    Engine e = make_walled_lattice(false, 2, false, 1.0, 0.0);
    auto floor = std::make_shared<PlaneWall>("rising floor", Eigen::Vector3d(0, 0, 0.1 - kR - 1e-3),
                                             Eigen::Vector3d::UnitZ(), 0);
    floor->set_velocity(Eigen::Vector3d(0.0, 0.0, 10.0));
    e.add_boundary(floor);
    return e;
  };
  const auto all = [](const Engine& e) { return static_cast<std::int32_t>(e.sphere_count()); };
  Engine a = make();
  std::string before;  // the state one step before the first boundary contact
  for (int k = 0; k < 1000 && boundary_contacts(a, 1, 0, all(a)) == 0; ++k) {
    std::stringstream state;
    a.save(state);
    before = state.str();
    a.step(1);
  }
  ASSERT_GT(boundary_contacts(a, 1, 0, all(a)), 0u);
  ASSERT_FALSE(before.empty());
  a.step(300);
  Engine b = make();
  std::istringstream in(before);
  b.load(in);
  b.step(301);
  EXPECT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions()));
  EXPECT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities()));
}

namespace {
// A boundary by range that reports a contact outside the range it was asked for.
class StrayRange final : public Boundary {
 public:
  [[nodiscard]] std::string name() const override { return "stray"; }
  [[nodiscard]] int material() const override { return 0; }
  void begin_step(double, double) override {}
  void find_contacts(const SphereView&, double, std::vector<BoundaryContact>&) override {}
  [[nodiscard]] bool finds_contacts_by_range() const override { return true; }
  void find_contacts_in(const SphereView& s, double, int, std::int32_t first, std::int32_t last,
                        std::vector<BoundaryContact>& out) override {
    BoundaryContact c;
    c.sphere = last < static_cast<std::int32_t>(s.position.size()) ? last : first - 1;
    c.gap = -1e-6;
    out.push_back(c);
  }
  void apply_contact_forces(std::span<const BoundaryContact>,
                            std::span<const Eigen::Vector3d>) override {}
  void apply_contact_forces_in(int, std::span<const BoundaryContact>,
                               std::span<const Eigen::Vector3d>) override {
    ADD_FAILURE() << "reactions applied although a narrow phase failed";
  }
  void end_step(double, double) override {}
  [[nodiscard]] Eigen::Vector3d force() const override { return Eigen::Vector3d::Zero(); }
  [[nodiscard]] Eigen::Vector3d moment() const override { return Eigen::Vector3d::Zero(); }
};
}  // namespace

TEST(BoundaryRanges, AContactOutsideTheAskedRangeIsAClearError) {
  Engine e = make_walled_lattice(false);
  e.add_boundary(std::make_shared<StrayRange>());
  try {
    e.step(1);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& err) {
    const std::string what = err.what();
    EXPECT_NE(what.find("'stray'"), std::string::npos) << what;
    EXPECT_NE(what.find("sphere range"), std::string::npos) << what;
  }
}
