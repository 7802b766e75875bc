#pragma once
// The phases pack_ballast and pack_crib_bed share (not installed): a random
// orientation, the progress reports over the phases, and a settle phase that
// ends at the rest test (DESIGN.md §6.5, eqs. (38a)-(38d)).
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "trackbed/granular/ballast_pack.hpp"
#include "trackbed/granular/clump_shape_random.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/rest.hpp"

namespace trackbed::granular::detail {

inline Eigen::Quaterniond random_orientation(ShapeRandom& rng) {
  // Shoemake's uniform random rotation.
  const double u1 = rng.uniform(), u2 = rng.uniform(), u3 = rng.uniform();
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const double t2 = 2.0 * std::numbers::pi * u2, t3 = 2.0 * std::numbers::pi * u3;
  return Eigen::Quaterniond(b * std::cos(t3), a * std::sin(t2), a * std::cos(t2), b * std::sin(t3))
      .normalized();
}

// The pack's progress over its phases (BallastPackParams::progress): the
// simulated time and steps of the finished phases plus the current one's.
class ProgressReporter {
 public:
  ProgressReporter(const BallastPackParams& p, int phases) : p_(p), count_(phases) {}
  // Counts `time` [s] and `steps` of earlier work (another reporter's phases)
  // as done before this reporter's first phase.
  void continue_after(double time, std::int64_t steps) {
    done_time_ = time;
    done_steps_ = steps;
  }
  // Starts phase `name` on `e`, to end by `limit` [s] of `e`'s time from now.
  void begin(const char* name, const Engine& e, double limit) {
    name_ = name;
    ++index_;
    t0_ = e.time();
    s0_ = e.step_count();
    limit_ = limit;
  }
  void end(const Engine& e) {
    done_time_ += e.time() - t0_;
    done_steps_ += e.step_count() - s0_;
  }
  // `m`: the last rest measures (nullptr while the stones are still falling).
  void report(const Engine& e, const RestMeasures* m) const {
    if (!p_.progress) return;
    PackProgress pr;
    pr.phase = name_;
    pr.phase_index = index_;
    pr.phase_count = count_;
    pr.time = done_time_ + (e.time() - t0_);
    // A phase checks its limit every rest interval, so it may pass it by one.
    const double slack = p_.rest.interval;
    pr.time_bound = done_time_ + limit_ + slack + (count_ - index_) * (p_.max_settle_time + slack);
    pr.steps = done_steps_ + (e.step_count() - s0_);
    pr.spheres = e.sphere_count();
    pr.rest = m ? m->failures(p_.rest) : "not tested while the stones fall";
    p_.progress(pr);
  }

 private:
  const BallastPackParams& p_;
  int count_;
  int index_ = 0;
  const char* name_ = "";
  double t0_ = 0.0, limit_ = 0.0, done_time_ = 0.0;
  std::int64_t s0_ = 0, done_steps_ = 0;
};

// Steps until the rest test holds twice in a row rest.interval apart (not
// before min_time); returns whether it did, with the last measures in `last`.
inline bool settle(Engine& e, double min_time, double mean_diameter, const BallastPackParams& p,
                   RestMeasures& last, const ProgressReporter& progress) {
  const double t0 = e.time();
  const auto chunk = std::max<std::int64_t>(1, std::llround(p.rest.interval / e.time_step()));
  bool passed_once = false;
  std::vector<Eigen::Vector3d> earlier;  // clump centres at the previous check
  for (int check = 1; e.time() - t0 < p.max_settle_time; ++check) {
    e.step(chunk);
    if (check % 20 == 0 && spdlog::should_log(spdlog::level::debug)) {
      spdlog::debug("pack_ballast: t = {:.3f} s, {}", e.time(),
                    measure_rest(e, mean_diameter).describe());
    }
    if (e.time() - t0 < min_time) {
      earlier.assign(e.clump_positions().begin(), e.clump_positions().end());
      progress.report(e, nullptr);
      continue;
    }
    last = measure_rest(e, mean_diameter, {}, earlier, chunk * e.time_step());
    earlier.assign(e.clump_positions().begin(), e.clump_positions().end());
    progress.report(e, &last);
    const bool ok = last.at_rest(p.rest);
    if (ok && passed_once) return true;
    passed_once = ok;
  }
  return false;
}

}  // namespace trackbed::granular::detail
