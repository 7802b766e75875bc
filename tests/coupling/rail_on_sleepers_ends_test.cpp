// The rail's extension beyond the section's ends (coupling/rail_on_sleepers.hpp,
// SleeperLayout::end_seats; DESIGN.md §9, the section's ends), on the Winkler test
// bed (winkler_sleepers.hpp): (1) the whole system is the discretely supported rail
// of the extended length under a static wheel anywhere on it; (2) the ends finding,
// quantified: the middle sleeper's share of a wheel over it for N = 5 with free ends
// and with the extension, against the infinite rail; (3) the energy balance of a
// wheel rolling from the extension over the section closes; (4) the state with an
// extension restores bit for bit, and one saved with another extension is refused.
#include <gtest/gtest.h>

#include <Eigen/SparseCholesky>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>

#include "trackbed/continuum/discretely_supported_rail.hpp"
#include "trackbed/coupling/rail_on_sleepers.hpp"
#include "winkler_sleepers.hpp"

using namespace trackbed;
using coupling::SleeperLayout;
using coupling::WheelLoad;
using coupling::testing::WinklerSleepers;

namespace {

constexpr double kG = 9.81;
constexpr double kWheel = 75e3;  // [N]
constexpr double kS = 0.6;       // [m], the sleeper spacing

// rail_on_sleepers_test.cpp's ramp: the quintic smoothstep over `ramp` [s].
WheelLoad ramped_wheel(double x, double force, double ramp) {
  return {[x](double) { return x; },
          [force, ramp](double t) {
            const double s = std::min(t / ramp, 1.0);
            return force * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
          }};
}

// The default support under one seat, damped to rest (as rail_on_sleepers_test.cpp).
continuum::SleeperSupport damped_bed() {
  continuum::SleeperSupport b;
  b.damping = 2e5;
  return b;
}

SleeperLayout layout(int sleepers, int end_seats, const continuum::SleeperSupport& end, double dt) {
  SleeperLayout l;
  l.sleepers = sleepers;
  l.sleeper_spacing = kS;
  l.elements_per_span = 4;
  l.time_step = dt;
  l.end_seats = end_seats;
  l.end_support = end;
  return l;
}

// A static wheel ramped in over 50 ms and held 70 ms more (dt = 10 us), the bed and
// the extension damped to rest: the sleepers' rail-seat forces then.
std::unique_ptr<WinklerSleepers> settled(int sleepers, int end_seats, double x, double g) {
  auto bed = std::make_unique<WinklerSleepers>(
      continuum::RailPad{}, damped_bed(), layout(sleepers, end_seats, damped_bed(), 1e-5), g,
      std::vector<WheelLoad>{ramped_wheel(x, kWheel, 0.05)});
  bed->step(12000);
  return bed;
}

}  // namespace

// The support for the track's equivalent stiffness: k_s = k_pad k_eq / (k_pad - k_eq),
// 40 MN/m for the slice's 30 MN/m under the default pad, and back through RailSeat.
TEST(RailExtension, SupportForTheTracksEquivalentStiffness) {
  const continuum::RailPad pad;
  const continuum::SleeperSupport s = continuum::support_for_equivalent_stiffness(pad, 50e6 * kS);
  EXPECT_NEAR(s.stiffness, 4e7, 1e-6);
  continuum::RailSeat seat;
  seat.support = continuum::support_for_equivalent_stiffness(pad, 2.2e7, 120.0, 1e4);
  EXPECT_NEAR(seat.equivalent_stiffness(), 2.2e7, 1e-6);
  EXPECT_EQ(seat.support.mass, 120.0);
  EXPECT_EQ(seat.support.damping, 1e4);
  try {
    (void)continuum::support_for_equivalent_stiffness(pad, 1.2e8);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("k_eq = 120000000"), std::string::npos) << e.what();
  }
}

// (1) Five DEM sleepers on Winkler springs equal to the extension's support, five
// extension seats beyond each end (6.0 m of rail past the section's 2.4 m): the
// whole is continuum::DiscretelySupportedRail of 14 spans from x = -3 m, loaded by
// the wheel, the rail's weight and the DEM sleepers' weight (the extension's
// sleepers carry none: they are at rest under it when the rail is laid). Both are
// exact for this beam, so what is left is the transient's remainder and round-off;
// the tolerances are rail_on_sleepers_test.cpp's static limit's (1e-6 P, 1e-6 w).
// Wheels on the left extension, at the section's first sleeper, inside it, and on
// the right extension near the rail's end.
TEST(RailExtension, WholeSystemIsTheDiscretelySupportedRailOfTheExtendedLength) {
  const int n = 5, m = 5, e = 4;
  continuum::RailSeat seat;
  seat.support = damped_bed();
  const continuum::DiscretelySupportedRail reference(continuum::RailSection{}, seat,
                                                     continuum::RailSpans{n - 1 + 2 * m, kS, e});
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(reference.stiffness());
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  const double x0 = -m * kS;  // the reference's x = 0
  for (const double a : {-2.63, -0.41, 0.0, 1.37, 4.97}) {
    const auto bed = settled(n, m, a, kG);
    const coupling::RailOnSleepers& rail = *bed->rail;
    ASSERT_EQ(rail.end_seat_count(), 2 * m);
    EXPECT_DOUBLE_EQ(rail.rail_start(), x0);
    EXPECT_NEAR(rail.rail_end(), (n - 1 + m) * kS, 1e-12);

    Eigen::VectorXd f = Eigen::VectorXd::Zero(reference.dof_count());
    reference.add_wheel_load(kWheel, a - x0, f);
    const continuum::HermiteBeam el = reference.element();
    const double q = el.mass_per_length * kG, l = el.length;
    for (int i = 0; i < reference.element_count(); ++i)
      f.segment<4>(2 * i) += Eigen::Vector4d(q * l / 2, q * l * l / 12, q * l / 2, -q * l * l / 12);
    for (int j = 0; j < n; ++j) f[reference.sleeper_dof(j + m)] += seat.support.mass * kG;
    const Eigen::VectorXd u = ldlt.solve(f);
    const Eigen::VectorXd seat_ref = reference.rail_seat_forces(u);
    const double w_ref = reference.rail_deflection(u, a - x0);

    double worst_seat = 0.0, worst_z = 0.0, worst_w = 0.0;
    for (int j = 0; j < n; ++j) {
      worst_seat = std::max(worst_seat, std::abs(rail.rail_seat_forces()[j] - seat_ref[j + m]));
      worst_z = std::max(worst_z,
                         std::abs(rail.seat_displacements()[j] - u[reference.sleeper_dof(j + m)]));
    }
    const Eigen::VectorXd z_end = rail.end_seat_displacements();
    for (int k = 0; k < 2 * m; ++k) {
      const int q_ref = k < m ? k : n + k;  // the reference's seat under extension seat k
      EXPECT_NEAR(rail.end_seat_position(k), reference.sleeper_position(q_ref) + x0, 1e-12);
      worst_seat = std::max(worst_seat, std::abs(rail.end_seat_forces()[k] - seat_ref[q_ref]));
      worst_z = std::max(worst_z, std::abs(z_end[k] - u[reference.sleeper_dof(q_ref)]));
    }
    for (double x = x0; x <= rail.rail_end(); x += 0.173)  // the deflection line
      worst_w = std::max(worst_w,
                         std::abs(rail.rail_deflection(x) - reference.rail_deflection(u, x - x0)));
    double seats = rail.rail_seat_forces().sum() + rail.end_seat_forces().sum();
    const double rail_weight = el.mass_per_length * kG * rail.length();
    std::printf(
        "wheel at x = %5.2f m: w %.6e m (reference %.6e); worst seat %.2e P, settlement %.2e w, "
        "line %.2e w; seats - (P + rail weight) %.2e P\n",
        a, rail.rail_deflection(a), w_ref, worst_seat / kWheel, worst_z / w_ref, worst_w / w_ref,
        (seats - kWheel - rail_weight) / kWheel);
    EXPECT_LT(worst_seat, 1e-6 * kWheel) << "x = " << a;
    EXPECT_LT(worst_z, 1e-6 * w_ref) << "x = " << a;
    EXPECT_LT(worst_w, 1e-6 * w_ref) << "x = " << a;
    EXPECT_NEAR(seats, kWheel + rail_weight, 1e-6 * kWheel);  // equilibrium
  }
}

// (2) The ends finding of DESIGN.md §9, quantified. The middle sleeper's share of a
// static 75 kN wheel over it, N = 5, no weight: free rail ends over the end sleepers
// (end_seats = 0), the extension of ceil(2.5 m / s) = 5 seats, and the rail mirrored
// at the section's roller ends (x = -s/2 and N s - s/2: images of the wheel every
// N s = 3 m), against the infinite rail (161 seats, the wheel over the middle one).
TEST(RailExtension, ExtensionGivesTheInfiniteRailsShare) {
  const int n = 5, middle = 2;
  const double a = middle * kS;
  continuum::RailSeat seat;
  seat.support = damped_bed();
  const int spans = 160, centre = spans / 2;
  const continuum::DiscretelySupportedRail infinite(continuum::RailSection{}, seat,
                                                    continuum::RailSpans{spans, kS, 4});
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(infinite.stiffness());
  Eigen::VectorXd f = Eigen::VectorXd::Zero(infinite.dof_count());
  infinite.add_wheel_load(kWheel, centre * kS, f);
  const double share_infinite = infinite.rail_seat_forces(ldlt.solve(f))[centre] / kWheel;
  f.setZero();
  for (int k = -8; k <= 8; ++k)  // the mirrored ends' images, to 24 m (e^(-beta 24) ~ 5e-13)
    infinite.add_wheel_load(kWheel, (centre + 5 * k) * kS, f);
  const double share_mirrored = infinite.rail_seat_forces(ldlt.solve(f))[centre] / kWheel;

  const int extension = static_cast<int>(std::ceil(2.5 / kS - 1e-9));
  ASSERT_EQ(extension, 5);
  const double share_free = settled(n, 0, a, 0.0)->rail->rail_seat_forces()[middle] / kWheel;
  const double share_extended =
      settled(n, extension, a, 0.0)->rail->rail_seat_forces()[middle] / kWheel;
  auto off = [&](double share) { return share / share_infinite - 1.0; };
  std::printf("middle sleeper's share of the wheel, N = %d:\n", n);
  std::printf("  infinite rail            %.5f\n", share_infinite);
  std::printf("  free ends (end_seats 0)  %.5f (%+.2f %%)\n", share_free, 100 * off(share_free));
  std::printf("  extension (end_seats %d)  %.5f (%+.3f %%)\n", extension, share_extended,
              100 * off(share_extended));
  std::printf("  mirrored ends            %.5f (%+.2f %%)\n", share_mirrored,
              100 * off(share_mirrored));
  EXPECT_LT(std::abs(off(share_extended)), 0.005);  // the brief's bound
  EXPECT_GT(std::abs(off(share_free)), 0.01);       // the finding: free ends are off
}

namespace {

struct Balance {
  double worst = 0.0;       // max over t of |E(t) - W(t)| [J]
  double work = 0.0;        // W at the end [J]
  double dissipated = 0.0;  // the extension's dashpots' share at the end [J]
};

// Undamped pads and bed, no gravity, five sleepers and five extension seats each
// side (`end_damping` on the extension's supports): the 75 kN wheel set on at t = 0
// at x = -2 m on the extension, rolling at 30 m/s over the section to x = 2.8 m.
// E = rail kinetic + strain + pad strain + the extension's kinetic, strain and
// dissipation + the sleepers' kinetic + bed strain; W = the wheel's work.
Balance energy_balance(double dt, double end_damping) {
  continuum::RailPad pad;
  pad.damping = 0.0;
  continuum::SleeperSupport bed, end;  // 150 kg, 40 MN/m, undamped
  end.damping = end_damping;
  WinklerSleepers track(pad, bed, layout(5, 5, end, dt), 0.0,
                        {WheelLoad::rolling(-2.0, 30.0, kWheel)});
  Balance b;
  const auto steps = static_cast<std::int64_t>(std::llround(0.16 / dt));
  track.engine.step(steps, [&] {
    track.rail->advance();
    const coupling::RailEnergies e = track.rail->energies();
    const double stored = e.rail_kinetic + e.rail_strain + e.pad_strain + e.end_seat_kinetic +
                          e.end_seat_strain + e.end_seat_dissipated + track.sleeper_kinetic() +
                          track.bed_strain();
    b.worst = std::max(b.worst, std::abs(stored - e.wheel_work));
    b.work = e.wheel_work;
    b.dissipated = e.end_seat_dissipated;
  });
  return b;
}

}  // namespace

// (3) The balance closes as rail_on_sleepers_dynamics_test.cpp's does (third order,
// 1e-5 of the work at 10 us): the extension is in the rail's Newmark system, which
// conserves its part exactly, so only the DEM sleepers' staggering is left. With
// dashpots on the extension's supports the balance holds with their dissipation.
TEST(RailExtension, EnergyBalanceOfARollingWheelCloses) {
  const double steps[] = {4e-5, 2e-5, 1e-5};
  double worst[3] = {}, work = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Balance b = energy_balance(steps[i], 0.0);
    worst[i] = b.worst;
    work = b.work;
    std::printf("dt %.0e s: wheel work %.6e J, worst |E - W| %.3e J (%.2e of W)\n", steps[i],
                b.work, b.worst, b.worst / b.work);
  }
  EXPECT_GT(work, 10.0);
  for (int i = 1; i < 3; ++i) {
    const double order = std::log2(worst[i - 1] / worst[i]);
    std::printf("order between dt %.0e and %.0e: %.3f\n", steps[i - 1], steps[i], order);
    EXPECT_GT(order, 2.8);
  }
  EXPECT_LT(worst[2], 1e-5 * work);

  const Balance damped = energy_balance(1e-5, 2e5);
  std::printf(
      "extension damped (2e5 N s/m): dissipated %.3e J (%.2e of W), worst |E - W| %.2e of W\n",
      damped.dissipated, damped.dissipated / damped.work, damped.worst / damped.work);
  EXPECT_GT(damped.dissipated, 1e-2 * damped.work);  // enough to be seen by the balance
  EXPECT_LT(damped.worst, 1e-5 * damped.work);
}

// (4) Save at 600 steps, run 600 more; a second bed built alike, loaded, runs the same
// 600: bit for bit, the extension included. A state saved with another extension (or
// none) is refused, naming both.
TEST(RailExtension, RestoresBitForBitAndRefusesAnotherExtension) {
  auto make = [](int end_seats) {
    return std::make_unique<WinklerSleepers>(
        continuum::RailPad{}, damped_bed(), layout(5, end_seats, damped_bed(), 1e-5), kG,
        std::vector<WheelLoad>{WheelLoad::rolling(-1.0, 30.0, kWheel),
                               WheelLoad::rolling(-3.5, 30.0, kWheel)});
  };
  auto a = make(3);
  a->step(600);
  std::stringstream engine_state, rail_state;
  a->engine.save(engine_state);
  a->rail->save_state(rail_state);
  a->step(600);
  auto b = make(3);
  b->engine.load(engine_state);
  b->rail->load_state(rail_state);
  b->step(600);
  EXPECT_EQ(a->rail->time(), b->rail->time());
  EXPECT_EQ(a->rail->displacement(), b->rail->displacement());
  EXPECT_EQ(a->rail->velocity(), b->rail->velocity());
  EXPECT_EQ(a->rail->rail_seat_forces(), b->rail->rail_seat_forces());
  EXPECT_EQ(a->rail->end_seat_forces(), b->rail->end_seat_forces());
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(a->sleepers[j]->pose().position, b->sleepers[j]->pose().position);
    EXPECT_EQ(a->sleepers[j]->pose().velocity, b->sleepers[j]->pose().velocity);
  }
  const coupling::RailEnergies ea = a->rail->energies(), eb = b->rail->energies();
  EXPECT_EQ(ea.wheel_work, eb.wheel_work);
  EXPECT_EQ(ea.pad_dissipated, eb.pad_dissipated);
  EXPECT_EQ(ea.end_seat_dissipated, eb.end_seat_dissipated);
  EXPECT_GT(ea.end_seat_dissipated, 0.0);
  EXPECT_NE(a->rail->end_seat_forces().norm(), 0.0);

  auto refused = [](WinklerSleepers& bed, std::stringstream& state) {
    state.clear();
    state.seekg(0);
    try {
      bed.rail->load_state(state);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  auto none = make(0);
  std::string m = refused(*none, rail_state);
  EXPECT_NE(m.find("saved with end_seats = 3"), std::string::npos) << m;
  EXPECT_NE(m.find("this rail has end_seats = 0"), std::string::npos) << m;
  std::stringstream free_state;
  none->rail->save_state(free_state);
  auto other = make(2);
  m = refused(*other, free_state);
  EXPECT_NE(m.find("saved with end_seats = 0"), std::string::npos) << m;
  EXPECT_NE(m.find("this rail has end_seats = 2"), std::string::npos) << m;
}

// Wheels anywhere on the extended rail load it, and nowhere beyond; the extension's
// parameters are checked and named.
TEST(RailExtension, ExtentAndBadInput) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  SleeperLayout l = layout(5, -1, {}, 1e-5);
  EXPECT_NE(message([&] { l.validate(); }).find("end_seats = -1"), std::string::npos);
  continuum::SleeperSupport soft;
  soft.stiffness = 0.0;
  l = layout(5, 2, soft, 1e-5);
  const std::string m = message([&] { l.validate(); });
  EXPECT_NE(m.find("end_support: sleeper support: stiffness k_s"), std::string::npos) << m;
  l = layout(5, 0, soft, 1e-5);  // no extension: its support is not used
  EXPECT_EQ(message([&] { l.validate(); }), "no error");

  WinklerSleepers bed(continuum::RailPad{}, damped_bed(), layout(3, 2, damped_bed(), 1e-5), 0.0,
                      {WheelLoad::rolling(-1.15, 0.0, kWheel), WheelLoad::rolling(3.5, 0.0, kWheel),
                       WheelLoad::rolling(-1.25, 0.0, kWheel)});
  bed.step(1);
  const coupling::RailEnergies e = bed.rail->energies();
  EXPECT_GT(e.wheel_work, 0.0);  // the wheel at -1.15 m, 0.05 m inside the rail
  EXPECT_NEAR(bed.rail->length(), 6 * kS, 1e-12);
  EXPECT_NO_THROW((void)bed.rail->rail_deflection(-1.2));
  EXPECT_NO_THROW((void)bed.rail->rail_deflection(2.4));
  EXPECT_NE(message([&] { (void)bed.rail->rail_deflection(2.41); }).find("[-1.2, 2.4]"),
            std::string::npos);
  // An end reckoned as rail_start() + length() is the end, though a rounding
  // past it (-3.6 + 8.4 = 4.800000000000001 m with 6 seats each side at
  // 0.6 m: the section's rail frames hit it).
  WinklerSleepers six(continuum::RailPad{}, damped_bed(), layout(3, 6, damped_bed(), 1e-5), 0.0,
                      {WheelLoad::rolling(0.6, 0.0, kWheel)});
  ASSERT_GT(six.rail->rail_start() + six.rail->length(), six.rail->rail_end());
  EXPECT_NO_THROW((void)six.rail->rail_deflection(six.rail->rail_start() + six.rail->length()));
  EXPECT_NE(message([&] { (void)six.rail->rail_deflection(4.8 + 1e-9); }).find("outside the rail"),
            std::string::npos);
  // The two wheels off the rail load nothing: the same run without them is the same.
  WinklerSleepers one(continuum::RailPad{}, damped_bed(), layout(3, 2, damped_bed(), 1e-5), 0.0,
                      {WheelLoad::rolling(-1.15, 0.0, kWheel)});
  one.step(1);
  EXPECT_EQ(one.rail->displacement(), bed.rail->displacement());
}

// (5) The extension's ground moved (set_end_ground): with the section's Winkler
// anchors and the extension's ground lowered by the same 2 mm, the whole track
// stands 2 mm lower and carries the wheel as before: the same seat forces (to
// the rest the damped bed reaches in 0.12 s) and every settlement 2 mm more. With
// the ground held, the section's sleepers alone lowered hang from the rail.
TEST(RailExtension, AGroundMovedWithTheSectionLowersTheWholeTrack) {
  const int n = 5, m = 5;
  const double x = 1.37, drop = 2e-3;
  const auto reference = settled(n, m, x, kG);
  for (const bool with_ground : {true, false}) {
    auto bed = std::make_unique<WinklerSleepers>(
        continuum::RailPad{}, damped_bed(), layout(n, m, damped_bed(), 1e-5), kG,
        std::vector<WheelLoad>{ramped_wheel(x, kWheel, 0.05)});
    for (int j = 0; j < n; ++j)
      bed->sleepers[static_cast<std::size_t>(j)]->set_spring_dashpot_anchor(
          bed->support[static_cast<std::size_t>(j)], bed->origin_z - drop, 0.0);
    if (with_ground) bed->rail->set_end_ground(drop, 0.0);
    EXPECT_EQ(bed->rail->end_ground(), with_ground ? drop : 0.0);
    bed->step(12000);
    const auto& r = *reference->rail;
    const auto& b = *bed->rail;
    double worst_seat = 0.0, worst_z = 0.0;
    for (int j = 0; j < n; ++j) {
      worst_seat =
          std::max(worst_seat, std::abs(b.rail_seat_forces()[j] - r.rail_seat_forces()[j]));
      worst_z =
          std::max(worst_z, std::abs(b.seat_displacements()[j] - r.seat_displacements()[j] - drop));
    }
    const Eigen::VectorXd zb = b.end_seat_displacements(), zr = r.end_seat_displacements();
    for (int k = 0; k < 2 * m; ++k) {
      worst_seat = std::max(worst_seat, std::abs(b.end_seat_forces()[k] - r.end_seat_forces()[k]));
      if (with_ground) worst_z = std::max(worst_z, std::abs(zb[k] - zr[k] - drop));
    }
    std::printf("ground %s: worst seat force change %.3e P, settlement off by %.3e m\n",
                with_ground ? "moved" : "held", worst_seat / kWheel, worst_z);
    if (with_ground) {
      EXPECT_LT(worst_seat, 1e-6 * kWheel);  // measured 1.0e-8 P
      EXPECT_LT(worst_z, 1e-6 * drop);       // 1.0e-13 m
    } else {
      // Held: a 2 mm drop of the section against 120 MN/m pads is a pull of the
      // order of the wheel itself.
      EXPECT_GT(worst_seat, 0.1 * kWheel);
    }
  }
  EXPECT_THROW(reference->rail->set_end_ground(std::nan(""), 0.0), std::invalid_argument);
}
