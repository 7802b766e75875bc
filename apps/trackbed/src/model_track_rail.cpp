// The track section's rail and wheels (DESIGN.md §9): the rail laid on the
// seated sleepers, the train's wheels rolling along it, the section's columns
// and rail frames.
#include "model_track.hpp"
#include "trackbed/app/load_history.hpp"
#include "trackbed/app/output.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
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
  // A half section's rail lies on the symmetry plane: half of it is modelled,
  // on half of each pad.
  const bool half = half_section();
  const double part = half ? 0.5 : 1.0;
  rail.second_moment *= part;
  rail.area *= part;
  rail.mass_per_length *= part;
  c::RailPad pad;
  pad.stiffness = part * sec.pad_stiffness;
  pad.damping = part * sec.pad_damping;
  cp::SleeperLayout layout;
  layout.sleepers = sec.sleepers;
  layout.sleeper_spacing = tp.sleeper_spacing;
  layout.elements_per_span = sec.elements_per_span;
  // The rail over the middle of each sleeper's top face: the slice's cross
  // section, whose one sleeper carries one rail seat's load (DESIGN.md §6).
  layout.seat_point =
      Eigen::Vector3d(half ? 0.25 * s_.sleeper.length : 0.0, 0.0, 0.5 * s_.sleeper.height);
  layout.rail_gravity = kG;
  layout.time_step = engine_.time_step();
  // The rail runs on past the section's ends on seats of the track's own
  // stiffness: a pad on a support of k_s, with k_pad k_s / (k_pad + k_s) =
  // k_eq = track_modulus x s, and a sleeper's mass (DESIGN.md §9); k_s as
  // the probe measured it on the section's sleepers where it ran.
  const double k_track = extension_track_modulus();
  layout.end_seats = sec.end_seats;
  if (sec.end_seats_auto && end_support_k_ > 0.0)
    layout.end_seats = std::max(
        sec.end_seats,
        static_cast<int>(std::ceil(3.0 / beam_wavenumber(tp.rail_bending_stiffness, k_track) /
                                       tp.sleeper_spacing -
                                   1e-9)));
  const double k_eq = part * k_track * tp.sleeper_spacing;
  if (layout.end_seats > 0) {
    if (end_support_k_ > 0.0) {
      layout.end_support.mass = sleeper_mass_;
      layout.end_support.stiffness = end_support_k_;
    } else {
      if (!(k_eq < pad.stiffness))
        throw std::invalid_argument(fmt::format(
            "the rail's extension seats are to have the track's stiffness k_eq = "
            "load.train.track_modulus x sleeper_spacing = {:.4g} N/m, which a pad of "
            "section.pad_stiffness = {:.4g} N/m in series with any support cannot reach: give a "
            "stiffer pad, a lower track modulus, or section.end_seats = 0",
            k_eq, pad.stiffness));
      layout.end_support = c::support_for_equivalent_stiffness(pad, k_eq, sleeper_mass_);
    }
    // The ballast's damping under each seat: the section's sleepers have it
    // from their contacts; without it the rail rings on the extension.
    layout.end_support.damping = part * sec.ballast_damping;
  }
  // The axles' distances behind the first one, as the slice's load has them.
  const auto& train = dynamic_cast<const TrainPassageLoad&>(*s_.load);
  const std::vector<double>& axles = train.axle_positions();
  const double x_obs = 0.5 * (sec.sleepers - 1) * tp.sleeper_spacing;
  const double* t0 = &t_load0_;
  std::vector<cp::WheelLoad> wheels;
  wheel_positions_.clear();
  // The rail's ends in its own coordinate (x = 0 at sleeper 1).
  const double rail_start = -layout.end_seats * tp.sleeper_spacing;
  if (x_obs - tp.lead_distance > rail_start)
    spdlog::warn(
        "load.train.lead_distance = {} m puts the first wheel on the rail at the start of a "
        "cycle ({} m from the middle sleeper, the rail starting {} m from it): it is loaded "
        "suddenly; give a lead distance above {} m",
        tp.lead_distance, tp.lead_distance, x_obs - rail_start, x_obs - rail_start);
  for (const double d : axles) {
    cp::WheelLoad w;
    const double behind = d - axles.front(), lead = tp.lead_distance, v = tp.speed;
    const double period = train.period();
    w.position = [t0, x_obs, lead, behind, v, period](double t) {
      return axle_position(t - *t0, x_obs, lead, behind, v, period);
    };
    const double p = rail_wheel_load();
    w.force = [p](double) { return p; };
    wheel_positions_.push_back(w.position);
    wheels.push_back(std::move(w));
  }
  rail_ = std::make_unique<cp::RailOnSleepers>(rail, pad, layout, sleepers_, std::move(wheels),
                                               engine_.time());
  impulses_.rail = rail_.get();
  rail_observer_ = std::make_unique<cp::RailStepObserver>(*rail_, &impulses_);
  end_ground_ = end_ground_rate_ = 0.0;
  if (layout.end_seats > 0 && sec.end_ground == "follows")
    impulses_.after_rail = [this](double dt) { follow_end_ground(dt); };
  coupled_->set_observer(rail_observer_.get());
  impulses_.max_seat_force.assign(static_cast<std::size_t>(sec.sleepers), 0.0);
  spdlog::info(
      "stage rail: UIC60 (E I {:.4g} N m^2, {:.2f} kg/m) on {} sleepers {} m apart and {} seats "
      "of {:.3g} N/m beyond each end, {} elements per span, pads {:.3g} N/m and {:.3g} N s/m; "
      "{} wheels of {:.4g} N at {:.1f} m/s, the first {} m before the middle sleeper at each "
      "cycle's start",
      rail.bending_stiffness(), rail.mass_per_length, sec.sleepers, tp.sleeper_spacing,
      layout.end_seats, k_eq, sec.elements_per_span, pad.stiffness, pad.damping, axles.size(),
      rail_wheel_load(), tp.speed, tp.lead_distance);
}

void TrackSimulation::locate_grid() {
  // Under each sleeper and half-way between two, at each x of [observation]
  // on the embankment top (the slice's six points generalised along y).
  const double sp = s_.load_parameters.train.sleeper_spacing;
  const int n = s_.section.sleepers;
  grid_.clear();
  grid_names_.clear();
  for (std::size_t i = 0; i < s_.observation.x.size(); ++i) {
    for (int k = 1; k < 2 * n; ++k) {
      const Eigen::Vector3d p(s_.observation.x[i], 0.5 * k * sp, emb_top_z_);
      const auto loc = model_->locate(p);
      if (!loc)
        throw std::invalid_argument(fmt::format(
            "the section's observation point ({}, {}, {}) m (observation.x[{}]) lies outside the "
            "FE mesh; fix [observation]",
            p.x(), p.y(), p.z(), i));
      grid_.push_back({loc->first, loc->second});
      grid_names_.push_back(fmt::format("top{}_{}{}_settlement_m", i + 1,
                                        k % 2 == 1 ? "under_sleeper" : "between_sleepers",
                                        k % 2 == 1 ? (k + 1) / 2 : k / 2));
    }
  }
  grid_zero_.assign(grid_.size(), 0.0);
}

void TrackSimulation::zero_grid() {
  for (std::size_t g = 0; g < grid_.size(); ++g)
    grid_zero_[g] = -c::displacement_at(model_->mesh(), grid_[g], newmark_->displacement()).z();
}

double TrackSimulation::extension_track_modulus() const {
  const TrainParameters& tp = s_.load_parameters.train;
  if (!(end_support_k_ > 0.0)) return tp.track_modulus;
  // The probe's support in series with the pad, per rail seat of the whole
  // track (a half section's seats are half ones), over the spacing.
  const double part = half_section() ? 0.5 : 1.0;
  const double k_pad = part * s_.section.pad_stiffness;
  return k_pad * end_support_k_ / (k_pad + end_support_k_) / part / tp.sleeper_spacing;
}

void TrackSimulation::follow_end_ground(double dt) {
  const TrainParameters& tp = s_.load_parameters.train;
  const double reach = 3.0 / beam_wavenumber(tp.rail_bending_stiffness, extension_track_modulus());
  const double x_end = (s_.section.sleepers - 1) * tp.sleeper_spacing;
  const double t = rail_->time();
  bool loaded = false;
  for (const auto& x : wheel_positions_) {
    const double xw = x(t);
    loaded = loaded || (xw > -reach && xw < x_end + reach);
  }
  // Unloaded, the section's sleepers stand at their permanent settlement:
  // the ground goes there over kFollow (no jolt); loaded, it holds.
  constexpr double kFollow = 0.02;  // [s]
  end_ground_rate_ = loaded ? 0.0 : (rail_->seat_displacements().mean() - end_ground_) / kFollow;
  end_ground_ += end_ground_rate_ * dt;
  rail_->set_end_ground(end_ground_, end_ground_rate_);
}

void TrackSimulation::section_columns(std::vector<std::string>& c) const {
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    c.push_back(fmt::format("sleeper{}_settlement_m", j + 1));
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    c.push_back(fmt::format("rail_seat{}_force_n", j + 1));
  c.emplace_back("rail_deflection_middle_m");
  c.emplace_back("rail_momentum_down_kg_m_s");
  c.emplace_back("end_seat_impulse_n_s");
  c.emplace_back("end_ground_m");
  c.insert(c.end(), grid_names_.begin(), grid_names_.end());
}

double TrackSimulation::rail_momentum() const {
  // p = m int wdot dx over the Hermite elements of length h: the cubics
  // integrate to h/2 for each end's w and +-h^2/12 for its theta.
  // The rail's DOFs come first; the extension's sleepers follow them.
  const Eigen::VectorXd& v = rail_->velocity();
  const cp::SleeperLayout& l = rail_->layout();
  const double h = l.sleeper_spacing / l.elements_per_span;
  const Eigen::Index dofs = 2 * ((l.sleepers - 1 + 2 * l.end_seats) * l.elements_per_span + 1);
  double p = 0.0;
  for (Eigen::Index i = 0; i + 3 < dofs; i += 2)
    p += 0.5 * h * (v[i] + v[i + 2]) + h * h / 12.0 * (v[i + 1] - v[i + 3]);
  return rail_->rail().mass_per_length * p;
}

void TrackSimulation::section_sample(std::vector<double>& row) const {
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    row.push_back(sleeper_z0s_.empty() ? 0.0 : sleeper_z0s_[j] - sleepers_[j]->pose().position.z());
  for (std::size_t j = 0; j < sleepers_.size(); ++j)
    row.push_back(rail_ ? rail_->rail_seat_forces()[static_cast<Eigen::Index>(j)] : 0.0);
  const double x_mid = 0.5 * (s_.section.sleepers - 1) * s_.load_parameters.train.sleeper_spacing;
  row.push_back(rail_ ? rail_->rail_deflection(x_mid) : 0.0);
  row.push_back(rail_ ? rail_momentum() : 0.0);
  row.push_back(impulses_.end_seat_impulse);
  row.push_back(end_ground_);
  for (std::size_t g = 0; g < grid_.size(); ++g)
    row.push_back(-c::displacement_at(model_->mesh(), grid_[g], newmark_->displacement()).z() -
                  grid_zero_[g]);
}

void TrackSimulation::write_rail_frame(int frame) const {
  if (!rail_) return;
  // The embankment top's vertical stress under and between the sleepers: its
  // uppermost Gauss points (the traffic part, less the seated state).
  std::string top = "x_m,y_m,z_m,szz_pa,szz_change_pa\n";
  const auto& pts = model_->material_points();
  const auto gp = static_cast<std::size_t>(model_->gauss_points_per_element());
  const auto& blocks = model_->mesh().element_block;
  double z_top = -1e300;
  for (std::size_t q = 0; q < pts.size(); ++q)
    if (blocks[q / gp] == emb_block_) z_top = std::max(z_top, gauss_xyz_[q].z());
  for (std::size_t q = 0; q < pts.size(); ++q) {
    if (blocks[q / gp] != emb_block_ || gauss_xyz_[q].z() < z_top - 1e-9) continue;
    top += fmt::format("{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", gauss_xyz_[q].x(), gauss_xyz_[q].y(),
                       gauss_xyz_[q].z(), pts[q].stress[2], pts[q].stress[2] - ref_szz_[q]);
  }
  write_file_atomic(ctx_.out_dir / fmt::format("embankment_top_{:06d}.csv", frame), top);
  std::string t = "x_m,deflection_m\n";
  const int n =
      static_cast<int>(std::lround(40.0 * rail_->length() / rail_->layout().sleeper_spacing));
  for (int i = 0; i <= n; ++i) {
    const double x = rail_->rail_start() + rail_->length() * i / n;
    t += fmt::format("{:.6g},{:.9g}\n", x, rail_->rail_deflection(x));
  }
  write_file_atomic(ctx_.out_dir / fmt::format("rail_{:06d}.csv", frame), t);
}

}  // namespace trackbed::app::detail
