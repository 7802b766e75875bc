#pragma once
// The test kind of issue 21's verification: the rail on pads on sleepers on a Winkler
// bed instead of ballast. The sleepers are free granular::RigidWall boxes of an engine
// without stones, vertical only, each on a spring-dashpot to fixed ground applied
// through the state-dependent load (granular/spring_dashpot_load.hpp), and the rail
// is a coupling::RailOnSleepers on them: the DEM side of the track section with the
// ballast replaced by continuum::SleeperSupport's spring.

#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "trackbed/continuum/rail_seat.hpp"
#include "trackbed/coupling/rail_on_sleepers.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::coupling::testing {

// The sleepers of the bed, added to `engine`: n sleepers s apart along x from
// `origin` (the seat point, 0.1 m above the body origin and `seat_offset` across,
// lies over origin + j s e_x), each a free, vertical-only 150 kg box (bed.mass) on
// its Winkler spring-dashpot, unstretched now; gravity g [m/s^2] on them. Sets
// layout.seat_point and layout.rail_gravity (= g) for the rail on them.
struct WinklerBed {
  std::vector<std::shared_ptr<granular::RigidWall>> sleepers;
  std::vector<int> support;  // index of each sleeper's Winkler spring-dashpot
};
inline WinklerBed add_winkler_sleepers(granular::Engine& engine,
                                       const continuum::SleeperSupport& bed, SleeperLayout& layout,
                                       double g, double seat_offset = 0.75,
                                       const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
  WinklerBed out;
  const int mat = engine.add_material(granular::Material::rigid(0.5, 0.5));
  granular::TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.125, -1.3, -0.1), Eigen::Vector3d(0.125, 1.3, 0.1));
  layout.seat_point = Eigen::Vector3d(0, seat_offset, 0.1);
  layout.rail_gravity = g;
  for (int j = 0; j < layout.sleepers; ++j) {
    granular::RigidPose pose;
    pose.position = Eigen::Vector3d(j * layout.sleeper_spacing, -seat_offset, 0.0) + origin;
    auto w = std::make_shared<granular::RigidWall>("sleeper " + std::to_string(j), box, mat, pose);
    const double m = bed.mass;
    w->set_free(m, Eigen::Vector3d(m * 0.6, m * 0.02, m * 0.6), Eigen::Vector3d(0, 0, -g));
    w->set_constraints(Eigen::Vector3d(0, 0, 1), true);
    granular::SpringDashpotLoad spring;
    spring.stiffness = bed.stiffness;
    spring.damping = bed.damping;
    spring.anchor = origin.z();  // the body origin's height: unstretched now
    out.support.push_back(w->add_spring_dashpot(spring));
    engine.add_boundary(w);
    out.sleepers.push_back(w);
  }
  return out;
}

struct WinklerSleepers {
  granular::Engine engine;
  std::vector<std::shared_ptr<granular::RigidWall>> sleepers;
  std::vector<int> support;  // index of each sleeper's Winkler spring-dashpot
  std::unique_ptr<RailOnSleepers> rail;
  continuum::SleeperSupport bed;
  double gravity = 0.0;
  double origin_z = 0.0;  // the sleepers' origins' height at rest [m]

  // The bed's sleepers (add_winkler_sleepers) in an engine of their own, and the
  // rail on them; the bed's springs unstretched at t = 0.
  WinklerSleepers(const continuum::RailPad& pad, const continuum::SleeperSupport& support_,
                  SleeperLayout layout, double g, std::vector<WheelLoad> wheels,
                  double seat_offset = 0.75,
                  const Eigen::Vector3d& origin = Eigen::Vector3d::Zero())
      : engine(settings(g)), bed(support_), gravity(g), origin_z(origin.z()) {
    WinklerBed b = add_winkler_sleepers(engine, bed, layout, g, seat_offset, origin);
    sleepers = std::move(b.sleepers);
    support = std::move(b.support);
    engine.set_time_step(layout.time_step);
    rail = std::make_unique<RailOnSleepers>(continuum::RailSection{}, pad, layout, sleepers,
                                            std::move(wheels));
  }
  static granular::EngineSettings settings(double g) {
    granular::EngineSettings s;
    s.gravity = Eigen::Vector3d(0, 0, -g);
    s.threads = 1;
    return s;
  }
  // n coupled steps.
  void step(std::int64_t n) {
    engine.step(n, [this] { rail->advance(); });
  }
  // The bed's spring force on sleeper j [N], upward positive (last end of step).
  [[nodiscard]] double support_force(int j) const {
    return sleepers[static_cast<std::size_t>(j)]->spring_dashpot_force(
        support[static_cast<std::size_t>(j)]);
  }
  // Sleepers' kinetic energy and the bed springs' strain energy [J] now.
  [[nodiscard]] double sleeper_kinetic() const {
    double e = 0.0;
    for (const auto& w : sleepers) e += 0.5 * bed.mass * w->pose().velocity.squaredNorm();
    return e;
  }
  [[nodiscard]] double bed_strain() const {
    double e = 0.0;
    for (const auto& w : sleepers) {
      const double z = w->pose().position.z() - origin_z;
      e += 0.5 * bed.stiffness * z * z;
    }
    return e;
  }
};

}  // namespace trackbed::coupling::testing
