#pragma once
// The phases pack_ballast and pack_crib_bed share (not installed): a random
// orientation, the progress reports over the phases, and a settle phase that
// ends at the rest test (DESIGN.md §6.5, eqs. (38a)-(38d)).
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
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
  // `limits` [s]: the longest each phase may run, in the order they run (a
  // settle's max_settle_time, a soft one's soft_settle_time, ...).
  ProgressReporter(const BallastPackParams& p, std::vector<double> limits)
      : p_(p), count_(static_cast<int>(limits.size())), limits_(std::move(limits)) {}
  // Counts `time` [s] and `steps` of earlier work (another reporter's phases)
  // as done before this reporter's first phase; the first `phases` of its own
  // limits are among them (a pour resumed from a cache point).
  void continue_after(double time, std::int64_t steps, int phases = 0) {
    done_time_ = time;
    done_steps_ = steps;
    index_ = phases;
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
  // `m`: the last rest measures (nullptr while the stones are still falling,
  // or while `untested` says why not).
  void report(const Engine& e, const RestMeasures* m,
              const char* untested = "not tested while the stones fall") const {
    if (!p_.progress) return;
    PackProgress pr;
    pr.phase = name_;
    pr.phase_index = index_;
    pr.phase_count = count_;
    pr.time = done_time_ + (e.time() - t0_);
    // A phase checks its limit every rest interval, so it may pass it by one.
    const double slack = p_.rest.interval;
    double later = 0.0;
    for (int k = index_; k < count_; ++k) later += limits_[static_cast<std::size_t>(k)] + slack;
    pr.time_bound = done_time_ + limit_ + slack + later;
    pr.steps = done_steps_ + (e.step_count() - s0_);
    pr.spheres = e.sphere_count();
    pr.rest = m ? m->failures(p_.rest) : untested;
    p_.progress(pr);
  }

 private:
  const BallastPackParams& p_;
  int count_;
  std::vector<double> limits_;
  int index_ = 0;
  const char* name_ = "";
  double t0_ = 0.0, limit_ = 0.0, done_time_ = 0.0;
  std::int64_t s0_ = 0, done_steps_ = 0;
};

// The bound [s] of a settle phase at the two-stiffness pour's soft modulus:
// max_settle_time times the steps' ratio sqrt(E / pour E) (eq. (7)), so that
// it may take as many steps as a phase at the stones' own stiffness. A soft
// phase that ends short of rest hands a moving bed to the stiff phases, whose
// steps are the costly ones.
inline double soft_settle_time(const BallastPackParams& p) {
  return p.pour_youngs_modulus > 0.0
             ? p.max_settle_time * std::sqrt(p.stone.youngs_modulus / p.pour_youngs_modulus)
             : p.max_settle_time;
}

// Steps until the rest test holds twice in a row rest.interval apart (not
// before min_time, and up to max_time [s], by default max_settle_time);
// returns whether it did, with the last measures in `last`.
inline bool settle(Engine& e, double min_time, double mean_diameter, const BallastPackParams& p,
                   RestMeasures& last, const ProgressReporter& progress, double max_time = 0.0) {
  const double t0 = e.time();
  const double limit = max_time > 0.0 ? max_time : p.max_settle_time;
  const auto chunk = std::max<std::int64_t>(1, std::llround(p.rest.interval / e.time_step()));
  bool passed_once = false;
  std::vector<Eigen::Vector3d> earlier;  // clump centres at the previous check
  int fastest = -1, same_fastest = 0;    // the fastest clump, for how many checks in a row
  for (int check = 1; e.time() - t0 < limit; ++check) {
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
    // What holds the fastest stone (or fails to), so that a bed that will not
    // settle says where and why: once a stone has been the fastest and too
    // fast for 40 checks in a row (0.2 s at rest.interval's default), and
    // every 40th check while it is the only measure that fails (the bed at
    // rest but for a few creeping stones, which take turns at the top).
    const bool fast = !(last.max_speed < p.rest.max_speed) && last.fastest_clump >= 0;
    same_fastest = fast && last.fastest_clump == fastest ? same_fastest + 1 : 0;
    fastest = fast ? last.fastest_clump : -1;
    RestCriteria but_speed = p.rest;
    but_speed.max_speed = std::numeric_limits<double>::infinity();
    const bool only_speed = fast && last.at_rest(but_speed);
    if ((same_fastest > 0 && same_fastest % 40 == 0) || (only_speed && check % 40 == 0))
      spdlog::info("pack: t = {:.3f} s, {} ({}); {}", e.time(),
                   only_speed ? "at rest but for its fastest stones" : "one stone keeps moving",
                   last.failures(p.rest), describe_clump(e, fastest));
    if (ok && passed_once) return true;
    passed_once = ok;
  }
  return false;
}

// Stiffens every elastic material of `e` by `factor` (> 0) over `duration`
// [s] of simulated time: geometrically, in steps of at most 5 %, the time step
// following the estimate of eqs. (7)-(8) at each (the two-stiffness pour,
// DESIGN.md §6.5). Each step is many contact durations long, so every overlap
// shrinks as its stones stiffen, instead of the whole bed's elastic energy
// times `factor` being set free at once.
inline void stiffen(Engine& e, double factor, double duration, const ProgressReporter& progress) {
  const int n =
      std::max(1, static_cast<int>(std::ceil(std::abs(std::log(factor)) / std::log(1.05))));
  std::vector<Material> start;
  for (std::size_t m = 0; m < e.material_count(); ++m)
    start.push_back(e.material(static_cast<int>(m)));
  for (int i = 1; i <= n; ++i) {
    const double f = std::pow(factor, static_cast<double>(i) / n);
    for (std::size_t m = 0; m < start.size(); ++m) {
      if (start[m].is_rigid()) continue;
      Material stiffer = start[m];
      stiffer.youngs_modulus = start[m].youngs_modulus * f;
      e.replace_material(static_cast<int>(m), stiffer);
    }
    e.set_time_step(e.estimate_time_step());
    e.step(std::max<std::int64_t>(1, std::llround(duration / n / e.time_step())));
    progress.report(e, nullptr, "not tested while the stones stiffen");
  }
}

// The phase `name` of the two-stiffness pour that stiffens `e`'s stones from
// the pour's modulus to the stones' own (BallastPackParams::pour_stiffening_time).
inline void stiffen_phase(Engine& e, const char* name, const BallastPackParams& p,
                          ProgressReporter& progress) {
  progress.begin(name, e, p.pour_stiffening_time);
  stiffen(e, p.stone.youngs_modulus / p.pour_youngs_modulus, p.pour_stiffening_time, progress);
  progress.end(e);
}

}  // namespace trackbed::granular::detail
