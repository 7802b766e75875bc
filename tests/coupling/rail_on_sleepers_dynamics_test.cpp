// The rail on DEM sleepers under a moving wheel (coupling/rail_on_sleepers.hpp) on
// the Winkler test bed (winkler_sleepers.hpp): (c) without dashpots the wheel's work
// is the energy of rail, pads, sleepers and bed springs to the staggered scheme's
// O(dt^2), and (d) below the critical speed the deflection history is
// continuum::run_moving_load's on the equivalent discretely supported rail, the
// difference vanishing with the step.
#include "trackbed/coupling/rail_on_sleepers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "trackbed/continuum/discretely_supported_rail.hpp"
#include "trackbed/continuum/rail_moving_load.hpp"
#include "winkler_sleepers.hpp"

using namespace trackbed;
using coupling::SleeperLayout;
using coupling::WheelLoad;
using coupling::testing::WinklerSleepers;

namespace {

constexpr double kWheel = 75e3;     // [N]
constexpr double kSpeed = 30.0;     // [m/s], 108 km/h; V_cr of the default track is ~770 m/s
constexpr double kStart = 1.5;      // [m], the wheel's x at t = 0 (sleeper 2.5 of 11)
constexpr double kDuration = 0.08;  // [s]: the wheel rolls to 3.9 m

SleeperLayout layout(double dt) {
  SleeperLayout l;
  l.sleepers = 11;  // 6 m
  l.sleeper_spacing = 0.6;
  l.elements_per_span = 4;
  l.time_step = dt;
  return l;
}

struct Balance {
  double worst = 0.0;  // max over t of |E(t) - W(t)| [J]
  double work = 0.0;   // W at the end [J]
};

// Undamped pads and bed, no gravity; the 75 kN wheel set on at t = 0 and rolling:
// E = rail kinetic + rail strain + pad strain + sleepers' kinetic + bed strain,
// W = the wheel's work, both from rest.
Balance energy_balance(double dt) {
  continuum::RailPad pad;
  pad.damping = 0.0;
  continuum::SleeperSupport bed;  // 150 kg, 40 MN/m, undamped
  WinklerSleepers track(pad, bed, layout(dt), 0.0, {WheelLoad::rolling(kStart, kSpeed, kWheel)});
  Balance b;
  const auto steps = static_cast<std::int64_t>(std::llround(kDuration / dt));
  track.engine.step(steps, [&] {
    track.rail->advance();
    const coupling::RailEnergies e = track.rail->energies();
    const double stored = e.rail_kinetic + e.rail_strain + e.pad_strain + track.sleeper_kinetic() +
                          track.bed_strain();
    b.worst = std::max(b.worst, std::abs(stored - e.wheel_work));
    b.work = e.wheel_work;
  });
  return b;
}

}  // namespace

// (c) The balance closes with the step: the rail's Newmark step conserves its part
// exactly (rail_moving_load.hpp), the sleepers' velocity Verlet has its bounded
// O(dt^2) energy error, and the pads' two sides differ by k dt^2 / 4 (a_n - a_{n+1})
// a step (the predicted rail, rail_on_sleepers.hpp). Measured: 5.6e-4, 7.1e-5 and
// 8.5e-6 of the wheel's work at dt = 40, 20, 10 us, third order (3.02, 3.07): the
// sleepers' second-order Verlet term is small for their slow (quasi-static) motion.
TEST(RailOnSleepersDynamics, EnergyBalanceClosesToSecondOrderInTheStep) {
  const double steps[] = {4e-5, 2e-5, 1e-5};
  double worst[3] = {}, work = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Balance b = energy_balance(steps[i]);
    worst[i] = b.worst;
    work = b.work;
    std::printf("dt %.0e s: wheel work %.6e J, worst |E - W| %.3e J (%.2e of W)\n", steps[i],
                b.work, b.worst, b.worst / b.work);
  }
  EXPECT_GT(work, 10.0);  // 75 kN over ~0.9 mm, and the vibration it set off
  for (int i = 1; i < 3; ++i) {
    const double order = std::log2(worst[i - 1] / worst[i]);
    std::printf("order between dt %.0e and %.0e: %.3f\n", steps[i - 1], steps[i], order);
    EXPECT_GT(order, 2.8);  // a first- or second-order balance cannot meet it
  }
  EXPECT_LT(worst[2], 1e-5 * work);
}

// (d) The same track as continuum::DiscretelySupportedRail (its sleepers as mass
// DOFs on k_s; the default damped pads), the same wheel, both from rest with the
// same dt, by continuum::run_moving_load: the deflection under the wheel and over
// sleeper 5 agree to the staggering error, second order in dt (the sleepers'
// explicit, extrapolated pad dashpot and their Verlet step against the reference's
// Newmark): measured 7.2e-5 and 1.8e-5 of the peak deflection at dt = 20 and 10 us
// (the sudden load's vibration included; 4.7e-4 and 1.2e-4 with undamped pads,
// whose vibration lasts).
TEST(RailOnSleepersDynamics, MovingLoadReproducesTheDiscretelySupportedRail) {
  const double obs = 3.0;  // [m], over sleeper 5
  const double steps[] = {2e-5, 1e-5};
  double worst[2] = {};
  for (int i = 0; i < 2; ++i) {
    const double dt = steps[i];
    const auto n = static_cast<int>(std::llround(kDuration / dt));
    continuum::RailSeat seat;  // 120 MN/m, 50 kN s/m; 150 kg on 40 MN/m
    const continuum::DiscretelySupportedRail reference(continuum::RailSection{}, seat,
                                                       continuum::RailSpans{10, 0.6, 4});
    continuum::MovingWheelLoad wheel;
    wheel.force = kWheel;
    wheel.speed = kSpeed;
    wheel.start = kStart;
    wheel.time_step = dt;
    wheel.steps = n;
    wheel.quasi_static_start = false;
    const continuum::MovingLoadHistory h = continuum::run_moving_load(reference, wheel, obs);

    WinklerSleepers track(seat.pad, seat.support, layout(dt), 0.0,
                          {WheelLoad::rolling(kStart, kSpeed, kWheel)});
    double peak = 0.0;
    int k = 0;
    track.engine.step(n, [&] {
      track.rail->advance();
      ++k;
      const double x = kStart + kSpeed * k * dt;
      peak = std::max(peak, std::abs(h.deflection_under_load[k]));
      worst[i] =
          std::max({worst[i], std::abs(track.rail->rail_deflection(x) - h.deflection_under_load[k]),
                    std::abs(track.rail->rail_deflection(obs) - h.observed_deflection[k])});
    });
    EXPECT_EQ(k, n);
    worst[i] /= peak;
    std::printf("dt %.0e s: peak deflection under the wheel %.6e m, worst difference %.3e of it\n",
                dt, peak, worst[i]);
  }
  EXPECT_LT(worst[1], 3e-5);
  EXPECT_GT(worst[0] / worst[1], 3.5);  // second order: halving dt quarters it
}
