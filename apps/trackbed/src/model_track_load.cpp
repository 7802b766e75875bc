// The track model's loaded stage: advancing, sampling, health checks, per-cycle records.
#include "dem_common.hpp"
#include "model_track.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/output.hpp"
#include "trackbed/app/run_control.hpp"

#include <fmt/format.h>

#include <cmath>

namespace trackbed::app::detail {

void TrackSimulation::advance_to(double t) {
  const double target = t_load0_ + t;
  while (coupled_->time() < target - 0.5 * coupled_->fe_time_step()) {
    const auto& rep = coupled_->step();
    interface_impulse_z_ += rep.applied.force.z() * rep.applied.window;
    if (stop_requested()) break;
  }
  track_stress();  // the largest stresses over every sample, not only the frames
}

std::vector<std::string> TrackSimulation::columns() const {
  std::vector<std::string> c{"time_s",
                             "load_n",
                             "sleeper_settlement_m",
                             "sleeper_velocity_m_s",
                             "sleeper_contact_force_n",
                             "interface_force_z_n",
                             "kinetic_energy_j",
                             "contacts",
                             "coordination_number",
                             "fe_reaction_z_n"};
  for (std::size_t i = 0; i < obs_.size(); ++i) {
    c.push_back(fmt::format("{}{}_settlement_m", i < 6 ? "embankment" : "foundation", i % 6 + 1));
  }
  // Last, so that the observation columns stay at 10..21 (end_cycle reads them).
  c.insert(c.end(), {"interface_impulse_z_n_s", "load_impulse_z_n_s", "dem_momentum_z_kg_m_s",
                     "shoulder_impulse_z_n_s"});
  if (is_section()) section_columns(c);
  return c;
}

void TrackSimulation::sample(std::vector<double>& row) const {
  row.clear();
  const auto e = engine_.energies();
  const auto contacts = engine_.contacts();
  // A section's load is the middle sleeper's rail-seat force.
  const double load = !is_section() ? s_.load->force(std::max(0.0, time()))
                      : rail_       ? rail_->rail_seat_forces()[sleeper_index_in_section()]
                                    : 0.0;
  const auto& pose = sleeper_->pose();
  const Eigen::VectorXd r = newmark_->reactions();
  double rz = 0.0;
  for (Eigen::Index i = 2; i < r.size(); i += 3) rz += r[i];
  row.insert(row.end(), {time(), load, sleeper_z0_ - pose.position.z(), -pose.velocity.z(),
                         -sleeper_->force().z(), coupled_->interface().force().z(),
                         e.kinetic_translational + e.kinetic_rotational,
                         static_cast<double>(contacts.size()), engine_.coordination_number(), rz});
  // The observation points by the continuum's interpolation (columns 10..21).
  for (std::size_t i = 0; i < obs_.size(); ++i) row.push_back(observation_settlement(i));
  // Momentum bookkeeping of the DEM side (ballast + sleeper): between two
  // rows, the change of its vertical momentum equals the impulse of gravity,
  // of the sleeper load and of the embankment's reaction (the y-walls are
  // frictionless): the end-to-end test checks it.
  double pz = 0.0;
  for (const auto& sl : sleepers_) pz += sleeper_mass_ * sl->pose().velocity.z();
  const auto cv = engine_.clump_velocities();
  for (std::size_t k = 0; k < cv.size(); ++k) pz += clump_mass_[k] * cv[k].z();
  row.insert(row.end(),
             {interface_impulse_z_, impulses_.load_impulse_z, pz, impulses_.wall_impulse_z});
  if (is_section()) section_sample(row);
}

void TrackSimulation::check_health() const {
  const auto e = engine_.energies();
  const double ke = e.kinetic_translational + e.kinetic_rotational;
  bool finite = std::isfinite(ke) && newmark_->displacement().allFinite();
  for (const auto& sl : sleepers_) finite = finite && sl->pose().position.allFinite();
  if (rail_) finite = finite && rail_->displacement().allFinite();
  // Work bound: the pack's potential energy scale plus the work the load can do.
  const double bound = pack_mass_ * kG * 0.5 + load_work_bound_;
  BlowupGuard guard;
  guard.max_overlap_ratio = 0.25;
  guard.check(time(), ke, bound, max_overlap_ratio(engine_, engine_.contacts()), finite);
  check_stones_in_model();
  check_bearing();
}

double TrackSimulation::observation_settlement(std::size_t i) const {
  const double uz = c::displacement_at(model_->mesh(), obs_[i], newmark_->displacement()).z();
  return -uz - (obs_zero_.empty() ? 0.0 : obs_zero_[i]);
}

// Bearing failure: the embankment top settles far beyond any elastic
// settlement (10 % of its height; the elastic one is ~p H / E, a fraction
// of a millimetre) or the sleeper sinks half the ballast layer.
void TrackSimulation::check_bearing() const {
  if (obs_zero_.empty()) return;  // not seated yet
  const double eh = s_.geometry.embankment_height;
  double worst = 0.0;
  std::size_t at = 0;
  for (std::size_t i = 0; i < std::min<std::size_t>(6, obs_.size()); ++i) {
    const double u = observation_settlement(i);
    if (u > worst) {
      worst = u;
      at = i;
    }
  }
  const double sleeper = sleeper_z0_ - sleeper_->pose().position.z();
  const double bh = s_.geometry.ballast_height;
  if (worst <= 0.1 * eh && sleeper <= 0.5 * bh) return;
  const BearingCheck bc = track_bearing_check(s_, pack_mass_);
  throw ModelFailure(
      "bearing failure",
      fmt::format(
          "bearing failure at t = {:.4g} s: the embankment top settled {:.1f} mm at x = {:.3f} m "
          "(bound {:.1f} mm, 10 % of its height) and the sleeper {:.1f} mm (bound {:.0f} mm): "
          "the embankment squeezes out. The peak load puts {:.3g} kPa (traffic) + {:.3g} kPa "
          "(dead) on its top against a limit pressure of about {:.3g} kPa (ratio {:.2f}). "
          "Lower the slice load (the load rule of [load.train]) or strengthen the embankment",
          time(), worst * 1e3, s_.observation_points[at].x(), 0.1 * eh * 1e3, sleeper * 1e3,
          0.5 * bh * 1e3, bc.traffic_pressure / 1e3, bc.dead_pressure / 1e3,
          bc.limit_pressure / 1e3, bc.ratio()));
}

void TrackSimulation::end_cycle(int) {
  per_cycle_sleeper_.push_back(sleeper_z0_ - sleeper_->pose().position.z());
  if (is_section()) {
    per_cycle_sleepers_.resize(sleepers_.size());
    for (std::size_t j = 0; j < sleepers_.size(); ++j)
      per_cycle_sleepers_[j].push_back(sleeper_z0s_[j] - sleepers_[j]->pose().position.z());
  }
  per_cycle_obs_.resize(obs_.size());
  double emb = 0.0, fdn = 0.0;
  for (std::size_t i = 0; i < obs_.size(); ++i) {
    const double u = observation_settlement(i);
    per_cycle_obs_[i].push_back(u);
    (i < 6 ? emb : fdn) += u / 6.0;
  }
  per_cycle_emb_.push_back(emb);
  per_cycle_fdn_.push_back(fdn);
  track_stress();
  write_cycles_csv();
}

// cycles.csv: the settlement at the end of every cycle, sleeper and each
// observation point (written whole each cycle: a resume rewrites it from
// the checkpointed values).
void TrackSimulation::write_cycles_csv() const {
  std::string t = "cycle,sleeper_settlement_m";
  for (std::size_t i = 0; i < obs_.size(); ++i)
    t += fmt::format(",{}_settlement_m", observation_name(i));
  // A section's sleepers, each (the column above is the middle one's).
  for (std::size_t j = 0; j < per_cycle_sleepers_.size(); ++j)
    t += fmt::format(",sleeper{}_settlement_m", j + 1);
  t += "\n";
  for (std::size_t c = 0; c < per_cycle_sleeper_.size(); ++c) {
    t += fmt::format("{},{:.17g}", c + 1, per_cycle_sleeper_[c]);
    for (std::size_t i = 0; i < obs_.size(); ++i)
      t += fmt::format(",{:.17g}", c < per_cycle_obs_.at(i).size() ? per_cycle_obs_[i][c] : NAN);
    for (const auto& v : per_cycle_sleepers_)
      t += fmt::format(",{:.17g}", c < v.size() ? v[c] : NAN);
    t += "\n";
  }
  write_file_atomic(ctx_.out_dir / "cycles.csv", t);
}

void TrackSimulation::track_stress() {
  max_ballast_ = std::max(max_ballast_, std::abs(sleeper_->force().z()) / footprint_);
  max_top_ = std::max(
      max_top_, std::abs(coupled_->interface().force().z()) / emb_top_area_ - top_stress_zero_);
  const auto& pts = model_->material_points();
  const auto gp = static_cast<std::size_t>(model_->gauss_points_per_element());
  const auto& blocks = model_->mesh().element_block;
  for (std::size_t q = 0; q < pts.size(); ++q) {
    const double d = std::abs(pts[q].stress[2] - ref_szz_[q]);
    if (blocks[q / gp] == emb_block_) {
      max_emb_ = std::max(max_emb_, d);
    } else {
      max_fdn_ = std::max(max_fdn_, d);
    }
  }
}

double TrackSimulation::sphere_steps() const {
  return static_cast<double>(engine_.step_count() - steps_before_load_) *
         static_cast<double>(engine_.sphere_count());
}

}  // namespace trackbed::app::detail
