// The track section's rail and wheels (DESIGN.md §9): the rail laid on the
// seated sleepers, the train's wheels rolling along it, the section's columns
// and rail frames.
#include "model_track.hpp"
#include "trackbed/app/load_history.hpp"
#include "trackbed/app/output.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>

namespace trackbed::app::detail {

namespace {

/// Where passage k of an axle `behind` [m] behind the train's first axle is
/// along the rail at loaded-stage time tau [s]: the first axle starts each
/// cycle `lead` [m] before the observed point x_obs (the slice's sleeper,
/// here the middle one), as in TrainPassageLoad; of the passages, the one
/// nearest x_obs (two never share a section: TrainPassageLoad refuses trains
/// that overlap on a sleeper).
double axle_position(double tau, double x_obs, double lead, double behind, double speed,
                     double period) {
  if (tau < 0.0) return -1e30;                            // before the loaded stage: no train
  const double x0 = x_obs - lead - behind + speed * tau;  // passage 0
  const double k = std::max(0.0, std::round((x0 - x_obs) / (speed * period)));
  return x0 - k * speed * period;
}

}  // namespace

void TrackSimulation::lay_rail() {
  const TrainParameters& tp = s_.load_parameters.train;
  const SectionSpec& sec = s_.section;
  c::RailSection rail = c::RailSection::uic60();
  rail.second_moment = tp.rail_bending_stiffness / rail.youngs_modulus;
  c::RailPad pad;
  pad.stiffness = sec.pad_stiffness;
  pad.damping = sec.pad_damping;
  cp::SleeperLayout layout;
  layout.sleepers = sec.sleepers;
  layout.sleeper_spacing = tp.sleeper_spacing;
  layout.elements_per_span = sec.elements_per_span;
  // The rail over the middle of each sleeper's top face: the slice's cross
  // section, whose one sleeper carries one rail seat's load (DESIGN.md §6).
  layout.seat_point = Eigen::Vector3d(0.0, 0.0, 0.5 * s_.sleeper.height);
  layout.rail_gravity = kG;
  layout.time_step = engine_.time_step();
  // The axles' distances behind the first one, as the slice's load has them.
  const auto& train = dynamic_cast<const TrainPassageLoad&>(*s_.load);
  const std::vector<double>& axles = train.axle_positions();
  const double x_obs = 0.5 * (sec.sleepers - 1) * tp.sleeper_spacing;
  const double* t0 = &t_load0_;
  std::vector<cp::WheelLoad> wheels;
  for (const double d : axles) {
    cp::WheelLoad w;
    const double behind = d - axles.front(), lead = tp.lead_distance, v = tp.speed;
    const double period = train.period();
    w.position = [t0, x_obs, lead, behind, v, period](double t) {
      return axle_position(t - *t0, x_obs, lead, behind, v, period);
    };
    const double p = tp.wheel_load;
    w.force = [p](double) { return p; };
    wheels.push_back(std::move(w));
  }
  rail_ = std::make_unique<cp::RailOnSleepers>(rail, pad, layout, sleepers_, std::move(wheels),
                                               engine_.time());
  impulses_.rail = rail_.get();
  impulses_.max_seat_force.assign(static_cast<std::size_t>(sec.sleepers), 0.0);
  spdlog::info(
      "stage rail: UIC60 (E I {:.4g} N m^2, {:.2f} kg/m) on {} sleepers {} m apart, {} elements "
      "per span, pads {:.3g} N/m and {:.3g} N s/m; {} wheels of {:.4g} N at {:.1f} m/s, the "
      "first {} m before the middle sleeper at each cycle's start",
      rail.bending_stiffness(), rail.mass_per_length, sec.sleepers, tp.sleeper_spacing,
      sec.elements_per_span, pad.stiffness, pad.damping, axles.size(), tp.wheel_load, tp.speed,
      tp.lead_distance);
}

void TrackSimulation::section_columns(std::vector<std::string>& c) const {
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    c.push_back(fmt::format("sleeper{}_settlement_m", j + 1));
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    c.push_back(fmt::format("rail_seat{}_force_n", j + 1));
  c.emplace_back("rail_deflection_middle_m");
  c.emplace_back("rail_momentum_down_kg_m_s");
}

double TrackSimulation::rail_momentum() const {
  // p = m int wdot dx over the Hermite elements of length h: the cubics
  // integrate to h/2 for each end's w and +-h^2/12 for its theta.
  const Eigen::VectorXd& v = rail_->velocity();
  const double h = rail_->layout().sleeper_spacing / rail_->layout().elements_per_span;
  double p = 0.0;
  for (Eigen::Index i = 0; i + 3 < v.size(); i += 2)
    p += 0.5 * h * (v[i] + v[i + 2]) + h * h / 12.0 * (v[i + 1] - v[i + 3]);
  return rail_->rail().mass_per_length * p;
}

void TrackSimulation::section_sample(std::vector<double>& row) const {
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    row.push_back(sleeper_z0s_.empty() ? 0.0 : sleeper_z0s_[j] - sleepers_[j]->pose().position.z());
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    row.push_back(rail_ ? rail_->rail_seat_forces()[static_cast<Eigen::Index>(j)] : 0.0);
  row.push_back(rail_ ? rail_->rail_deflection(0.5 * rail_->length()) : 0.0);
  row.push_back(rail_ ? rail_momentum() : 0.0);
}

void TrackSimulation::write_rail_frame(int frame) const {
  if (!rail_) return;
  std::string t = "x_m,deflection_m\n";
  const int n = 40 * (rail_->sleeper_count() - 1);
  for (int i = 0; i <= n; ++i) {
    const double x = rail_->length() * i / n;
    t += fmt::format("{:.6g},{:.9g}\n", x, rail_->rail_deflection(x));
  }
  write_file_atomic(ctx_.out_dir / fmt::format("rail_{:06d}.csv", frame), t);
}

}  // namespace trackbed::app::detail
