// The rail on its pads on DEM sleepers (coupling/rail_on_sleepers.hpp), on the
// Winkler test bed (winkler_sleepers.hpp): its static limit is the discretely
// supported rail's direct stiffness solution (continuum::DiscretelySupportedRail,
// the same k_s and the sleepers' weight), its rail-seat forces balance the wheel
// and the rail's weight, the seats follow the sleepers' pose (rotation included),
// and its state restores bit for bit.
#include "trackbed/coupling/rail_on_sleepers.hpp"

#include <gtest/gtest.h>

#include <Eigen/SparseCholesky>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "trackbed/continuum/discretely_supported_rail.hpp"
#include "winkler_sleepers.hpp"

using namespace trackbed;
using coupling::RailOnSleepers;
using coupling::SleeperLayout;
using coupling::WheelLoad;
using coupling::testing::WinklerSleepers;

// Counts the test program's heap allocations (for AdvanceAllocatesNothing).
namespace {
std::atomic<long> allocations{0};
}  // namespace
// Out of line, so that GCC does not pair an inlined free with a new-expression.
[[gnu::noinline]] void* operator new(std::size_t size) {
  allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

constexpr double kG = 9.81;
constexpr double kWheel = 75e3;  // [N], the study's wheel load

// A wheel load ramped in over `ramp` [s] by the quintic smoothstep, so that the
// rail's pinned-pinned modes (about 1 kHz, nodes at the sleepers: the pads'
// dashpots do not damp them) are left with (1 / (omega ramp))^3 ~ 1e-8 of the load.
WheelLoad ramped_wheel(double x, double force, double ramp) {
  return {[x](double) { return x; },
          [force, ramp](double t) {
            const double s = std::min(t / ramp, 1.0);
            return force * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
          }};
}

// The default bed under one rail seat, damped to rest (critical for the sleeper on
// k_pad + k_s is about 2 sqrt((k_pad + k_s) m_s) = 3.1e5 N s/m).
continuum::SleeperSupport damped_bed() {
  continuum::SleeperSupport b;
  b.damping = 2e5;
  return b;
}

SleeperLayout layout(int sleepers, int elements_per_span, double dt) {
  SleeperLayout l;
  l.sleepers = sleepers;
  l.sleeper_spacing = 0.6;
  l.elements_per_span = elements_per_span;
  l.time_step = dt;
  return l;
}

}  // namespace

// (a), (b) The static limit. Nine sleepers (4.8 m), a 75 kN wheel 0.17 m into the
// fifth span, ramped in over 50 ms and held 70 ms more, dt = 10 us. Reference: the
// discretely supported rail of the same layout, pad and support (k_s = 40 MN/m),
// solved directly (LDL^T of its K) under the wheel and the rail's weight (consistent
// nodal loads of m g); the sleepers' weight sinks every seat, rail and all, by
// m_s g / k_s and changes no rail-seat force. Both are exact for this beam (the
// Hermite cubics hold the homogeneous solutions), so what is left is the transient's
// remainder and round-off.
TEST(RailOnSleepers, StaticLimitIsTheDiscretelySupportedRailsSolution) {
  const int n = 9, e = 4;
  const double a = 4 * 0.6 + 0.17, dt = 1e-5;
  const continuum::RailPad pad;  // 120 MN/m, 50 kN s/m
  WinklerSleepers bed(pad, damped_bed(), layout(n, e, dt), kG, {ramped_wheel(a, kWheel, 0.05)});
  bed.step(12000);

  continuum::RailSeat seat;
  seat.pad = pad;
  seat.support = damped_bed();
  const continuum::DiscretelySupportedRail reference(continuum::RailSection{}, seat,
                                                     continuum::RailSpans{n - 1, 0.6, e});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(reference.dof_count());
  reference.add_wheel_load(kWheel, a, f);
  const continuum::HermiteBeam el = reference.element();
  const double q = el.mass_per_length * kG, l = el.length;
  for (int i = 0; i < reference.element_count(); ++i)
    f.segment<4>(2 * i) += Eigen::Vector4d(q * l / 2, q * l * l / 12, q * l / 2, -q * l * l / 12);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(reference.stiffness());
  const Eigen::VectorXd u = ldlt.solve(f);
  const Eigen::VectorXd seat_ref = reference.rail_seat_forces(u);
  const double sink = seat.support.mass * kG / seat.support.stiffness;

  const Eigen::VectorXd& seat_force = bed.rail->rail_seat_forces();
  double worst_seat = 0.0;
  for (int j = 0; j < n; ++j) {
    worst_seat = std::max(worst_seat, std::abs(seat_force[j] - seat_ref[j]));
    std::printf("sleeper %d: rail-seat force %.6f N, reference %.6f N\n", j, seat_force[j],
                seat_ref[j]);
  }
  const double w = bed.rail->rail_deflection(a), w_ref = reference.rail_deflection(u, a) + sink;
  std::printf("w under the wheel %.9e m, reference %.9e m (relative %.2e); worst seat %.2e P\n", w,
              w_ref, (w - w_ref) / w_ref, worst_seat / kWheel);
  // The issue asks 0.5 %; the remainder of the transient and round-off leave ~1e-9.
  EXPECT_LT(worst_seat, 1e-6 * kWheel);
  EXPECT_NEAR(w, w_ref, 1e-6 * w_ref);
  for (int j = 0; j < n; ++j)  // every seat's settlement, the rail over it too
    EXPECT_NEAR(bed.rail->seat_displacements()[j], u[reference.sleeper_dof(j)] + sink,
                1e-6 * w_ref);

  // (b) Equilibrium at rest: the rail-seat forces carry the wheel and the rail's
  // weight; the bed's springs carry that and the sleepers' weight.
  const double rail_weight = el.mass_per_length * kG * bed.rail->length();
  double seats = 0.0, springs = 0.0;
  for (int j = 0; j < n; ++j) {
    seats += seat_force[j];
    springs += bed.support_force(j);
  }
  EXPECT_NEAR(seats, kWheel + rail_weight, 1e-6 * kWheel);
  EXPECT_NEAR(springs, kWheel + rail_weight + n * seat.support.mass * kG, 1e-6 * kWheel);
}

// The seat follows the sleeper's pose, rotation included: a sleeper rolling about
// the track axis by phi(t) = phi_0 sin(Omega t) (prescribed) moves its seat point
// r = (0, y, h) to height y sin(phi) + h cos(phi), at the rate
// phi' (y cos(phi) - h sin(phi)).
TEST(RailOnSleepers, SeatsFollowTheSleepersPoseWithRotation) {
  const double y = 0.75, h = 0.1, phi0 = 0.02, omega = 40.0, dt = 1e-5;
  granular::EngineSettings settings;
  settings.gravity.setZero();
  settings.threads = 1;
  granular::Engine engine(settings);
  const int mat = engine.add_material(granular::Material::rigid(0.5, 0.5));
  granular::TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.125, -1.3, -0.1), Eigen::Vector3d(0.125, 1.3, 0.1));
  std::vector<std::shared_ptr<granular::RigidWall>> sleepers;
  for (int j = 0; j < 3; ++j) {
    auto w = std::make_shared<granular::RigidWall>("sleeper", box, mat);
    const double x = 0.6 * j, amplitude = phi0 * (j + 1);
    w->set_prescribed_motion([x, amplitude, omega](double t) {
      granular::RigidPose p;
      p.position = Eigen::Vector3d(x, -0.75, 0.0);
      const double phi = amplitude * std::sin(omega * t);
      p.orientation = Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX());
      p.angular_velocity = Eigen::Vector3d(amplitude * omega * std::cos(omega * t), 0, 0);
      return p;
    });
    engine.add_boundary(w);
    sleepers.push_back(w);
  }
  engine.set_time_step(dt);
  SleeperLayout l = layout(3, 2, dt);
  l.seat_point = Eigen::Vector3d(0, y, h);
  l.rail_gravity = 0.0;
  RailOnSleepers rail(continuum::RailSection{}, continuum::RailPad{}, l, sleepers, {});
  engine.step(3000, [&] { rail.advance(); });
  EXPECT_NEAR(rail.time(), engine.time(), 1e-15);
  for (int j = 0; j < 3; ++j) {
    const double amplitude = phi0 * (j + 1), t = engine.time();
    const double phi = amplitude * std::sin(omega * t),
                 rate = amplitude * omega * std::cos(omega * t);
    EXPECT_NEAR(rail.seat_displacements()[j], h - (y * std::sin(phi) + h * std::cos(phi)), 1e-15);
    EXPECT_NEAR(rail.seat_velocities()[j], -rate * (y * std::cos(phi) - h * std::sin(phi)), 1e-13);
  }
}

// Save at 600 steps, run 600 more; a second bed built alike, loaded (engine and
// rail), runs the same 600: every number the same, bit for bit.
TEST(RailOnSleepers, RestoresBitForBit) {
  auto make = [] {
    return std::make_unique<WinklerSleepers>(
        continuum::RailPad{}, damped_bed(), layout(5, 3, 1e-5), kG,
        std::vector<WheelLoad>{WheelLoad::rolling(0.3, 30.0, kWheel),
                               WheelLoad::rolling(-0.5, 30.0, kWheel)});
  };
  auto a = make();
  a->step(600);
  std::stringstream engine_state, rail_state;
  a->engine.save(engine_state);
  a->rail->save_state(rail_state);
  a->step(600);
  auto b = make();
  b->engine.load(engine_state);
  b->rail->load_state(rail_state);
  b->step(600);
  EXPECT_EQ(a->rail->time(), b->rail->time());
  EXPECT_EQ(a->rail->displacement(), b->rail->displacement());
  EXPECT_EQ(a->rail->velocity(), b->rail->velocity());
  EXPECT_EQ(a->rail->rail_seat_forces(), b->rail->rail_seat_forces());
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(a->sleepers[j]->pose().position, b->sleepers[j]->pose().position);
    EXPECT_EQ(a->sleepers[j]->pose().velocity, b->sleepers[j]->pose().velocity);
  }
  const coupling::RailEnergies ea = a->rail->energies(), eb = b->rail->energies();
  EXPECT_EQ(ea.wheel_work, eb.wheel_work);
  EXPECT_EQ(ea.pad_dissipated, eb.pad_dissipated);
  EXPECT_GT(ea.wheel_work, 0.0);

  // A layout mismatch is named.
  WinklerSleepers c(continuum::RailPad{}, damped_bed(), layout(5, 2, 1e-5), kG, {});
  rail_state.clear();
  rail_state.seekg(0);
  try {
    c.rail->load_state(rail_state);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("layout"), std::string::npos) << e.what();
  }
}

// The rail's step is in the DEM's step loop: no allocation in it (the work vectors
// are sized once; the natural-ordering LDL^T solves without scratch).
TEST(RailOnSleepers, AdvanceAllocatesNothing) {
  WinklerSleepers bed(
      continuum::RailPad{}, damped_bed(), layout(7, 4, 1e-5), kG,
      {WheelLoad::rolling(0.5, 30.0, kWheel), WheelLoad::rolling(-2.0, 30.0, kWheel)});
  bed.step(10);
  const long probe = allocations.load();
  {
    std::vector<double> v(10);
    EXPECT_EQ(v.size(), 10u);
  }
  ASSERT_EQ(allocations.load() - probe, 1);  // the counter sees an allocation
  const long before = allocations.load();
  for (int k = 0; k < 100; ++k) bed.rail->advance();
  EXPECT_EQ(allocations.load() - before, 0);
}

// The same with the rail's extension (its seats in the rail's own system).
TEST(RailOnSleepers, AdvanceWithAnExtensionAllocatesNothing) {
  SleeperLayout l = layout(5, 4, 1e-5);
  l.end_seats = 5;
  l.end_support = damped_bed();
  WinklerSleepers bed(
      continuum::RailPad{}, damped_bed(), l, kG,
      {WheelLoad::rolling(-2.0, 30.0, kWheel), WheelLoad::rolling(-4.5, 30.0, kWheel)});
  bed.step(10);
  const long before = allocations.load();
  for (int k = 0; k < 100; ++k) bed.rail->advance();
  EXPECT_EQ(allocations.load() - before, 0);
}

TEST(RailOnSleepers, RejectsBadInputNamingIt) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  SleeperLayout l = layout(1, 4, 1e-5);
  EXPECT_NE(message([&] { l.validate(); }).find("sleepers = 1"), std::string::npos);
  l = layout(5, 4, 0.0);
  EXPECT_NE(message([&] { l.validate(); }).find("time_step"), std::string::npos);
  // Sleepers not s apart: the sleeper is named.
  WinklerSleepers bed(continuum::RailPad{}, damped_bed(), layout(3, 2, 1e-5), kG, {});
  SleeperLayout wide = layout(3, 2, 1e-5);
  wide.sleeper_spacing = 0.65;
  wide.seat_point = bed.rail->layout().seat_point;
  const std::string m = message([&] {
    RailOnSleepers r(continuum::RailSection{}, continuum::RailPad{}, wide, bed.sleepers, {});
  });
  EXPECT_NE(m.find("sleeper 1's seat point lies 0.6 m"), std::string::npos) << m;
  EXPECT_NE(message([&] { (void)bed.rail->rail_deflection(1.3); }).find("x = 1.3"),
            std::string::npos);
}
