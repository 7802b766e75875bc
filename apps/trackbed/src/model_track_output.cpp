// The track model's outputs: frames (VTK and figure CSVs) and the run summary's values.
#include "dem_common.hpp"
#include "model_track.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/output.hpp"
#include "trackbed/app/plastic_zone.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

namespace trackbed::app::detail {

void TrackSimulation::write_frame(int frame) {
  write_dem_frame(engine_, s_.output, ctx_.out_dir, frame, time(), particles_pvd_, chains_pvd_);
  newmark_->update_material_points();
  const auto& mesh = model_->mesh();
  std::vector<c::VtuField> pd;
  pd.push_back(c::vector_field_from_dofs("displacement", newmark_->displacement()));
  const auto stress = model_->nodal_stress();
  pd.push_back(c::symmetric_tensor_field("stress", stress));
  const auto eps = model_->nodal_eq_plastic_strain();
  pd.push_back(c::scalar_field("eq_plastic_strain", eps));
  const std::string name = fmt::format("substructure_{:06d}.vtu", frame);
  c::write_vtu(ctx_.out_dir / name, mesh, pd);
  fe_pvd_.add(time(), ctx_.out_dir / name);
  // Side-view force chains and substructure fields for the figures, as CSV
  // (each written whole and checked, as every output).
  std::string chains = "xa,za,xb,zb,force_n\n";
  const auto x = engine_.sphere_positions();
  for (const auto& ct : engine_.contacts()) {
    const double fn = std::abs(ct.force.dot(ct.normal));
    if (fn < s_.output.force_threshold) continue;
    const Eigen::Vector3d a = x[static_cast<std::size_t>(ct.sphere_a)];
    const Eigen::Vector3d b =
        ct.sphere_b >= 0 ? x[static_cast<std::size_t>(ct.sphere_b)] : ct.point;
    chains += fmt::format("{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", a.x(), a.z(), b.x(), b.z(), fn);
  }
  write_file_atomic(ctx_.out_dir / fmt::format("chains_{:06d}.csv", frame), chains);
  std::string fe = "x,z,szz_pa,szz_change_pa,eq_plastic_strain\n";
  const auto& pts = model_->material_points();
  for (std::size_t q = 0; q < pts.size(); ++q) {
    if (std::abs(gauss_xyz_[q].y() - mid_y_) > gauss_band_) continue;
    fe += fmt::format("{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", gauss_xyz_[q].x(), gauss_xyz_[q].z(),
                      pts[q].stress[2], pts[q].stress[2] - ref_szz_[q], pts[q].eq_plastic_strain);
  }
  write_file_atomic(ctx_.out_dir / fmt::format("substructure_{:06d}.csv", frame), fe);
  write_rail_frame(frame);
  frame_times_.push_back(time());
  track_stress();
}

std::vector<std::pair<std::string, double>> TrackSimulation::time_split() const {
  std::vector<std::pair<std::string, double>> t{
      {"dem (with the FE interface)", coupled_->dem_seconds()}, {"fe", coupled_->fe_seconds()}};
  const g::StepTimings& st = engine_.step_timings();
  t.emplace_back("dem: clump integration", st.integration);
  t.emplace_back("dem: neighbour-list builds", st.neighbor_builds);
  t.emplace_back("dem: force pass", st.force_pass);
  t.emplace_back("dem: pair loop (thread-s)", g::StepTimings::total(st.pair_loop));
  // The boundaries by role: the FE interface (its narrow phase with the contact
  // forces, its nodal loads, its faces' motion per DEM step), the sleeper (its
  // contacts, its own motion), the walls.
  double walls = 0.0;
  for (std::size_t b = 0; b < st.boundary_hooks.size(); ++b) {
    const double contacts = b < st.boundary_contacts.size() ? st.boundary_contacts[b] : 0.0;
    const double reactions = b < st.boundary_reactions.size() ? st.boundary_reactions[b] : 0.0;
    if (static_cast<int>(b) == coupled_->interface_index()) {
      t.emplace_back("dem: FE interface narrow phase (thread-s)", contacts);
      t.emplace_back("dem: FE interface nodal loads (thread-s)", reactions);
      t.emplace_back("dem: FE interface face motion", st.boundary_hooks[b]);
    } else if (static_cast<int>(b) == sleeper_index_) {
      t.emplace_back("dem: sleeper (thread-s)", contacts + reactions + st.boundary_hooks[b]);
    } else {
      walls += contacts + reactions + st.boundary_hooks[b];
    }
  }
  t.emplace_back("dem: walls (thread-s)", walls);
  return t;
}

void TrackSimulation::summarize(RunSummary& sum) const {
  if (newmark_) {
    // The FE's Newton work (run.log only: the summary's values stay those of
    // every earlier run), counted since this process built the solver.
    const auto& n = newmark_->newton_counts();
    const double steps = static_cast<double>(std::max(1L, n.steps));
    spdlog::info(
        "FE Newton: {} steps, {:.3f} iterations and {:.3f} solves per step, {} tangent "
        "iterations; the reused factor solved in {} precision",
        n.steps, static_cast<double>(n.iterations) / steps, static_cast<double>(n.solves) / steps,
        n.tangent_iterations, newmark_->reused_factor_single_precision() ? "single" : "double");
  }
  sum.spheres = engine_.sphere_count();
  sum.clumps = engine_.clump_count();
  sum.dem_mass_kg = pack_mass_;
  sum.elements = model_->mesh().elements.size();
  sum.dem_steps = static_cast<std::uint64_t>(engine_.step_count());
  sum.fe_steps = coupled_->step_count();
  sum.dem_dt_s = engine_.time_step();
  sum.time_split_s = time_split();
  sum.sleeper_settlement_m = per_cycle_sleeper_;
  sum.embankment_settlement_m = per_cycle_emb_;
  sum.foundation_settlement_m = per_cycle_fdn_;
  // Each the largest over every time-series sample and frame of the loaded stage.
  sum.max_stress_pa = {
      {"ballast: mean vertical stress under the sleeper (contact force / footprint)", max_ballast_},
      {"embankment top: mean vertical traffic stress over the loaded top (interface force / "
       "top area, less its seated value)",
       max_top_},
      {"embankment: largest Gauss-point |sigma_zz| change since seating", max_emb_},
      {"foundation: largest Gauss-point |sigma_zz| change since seating", max_fdn_}};
  // The plastic zone: the embankment's Gauss points whose accumulated
  // equivalent plastic strain exceeds output.plastic_strain_threshold, each
  // standing for its weight x |J|; every point that yielded at all is
  // reported apart (a strain of 1e-9 is yielding too, but no plastic zone
  // one would draw).
  const double threshold = s_.output.plastic_strain_threshold;
  const PlasticZone zone =
      plastic_zone(*model_, gauss_volume_, gauss_xyz_, threshold, emb_top_z_, emb_block_);
  sum.plastic_zone_volume_m3 = zone.volume;
  sum.plastic_zone_depth_m = zone.depth;
  sum.values.emplace_back("yielded_volume_m3", zone.yielded_volume);
  // A section's zone when the train started: the probe's DF P on every
  // sleeper at once loads the embankment as the slice's load rule does.
  if (rail_) sum.values.emplace_back("plastic_zone_before_loading_m3", plastic_before_loading_);
  const auto& pts = model_->material_points();
  const auto& blocks = model_->mesh().element_block;
  const auto gp = static_cast<std::size_t>(model_->gauss_points_per_element());
  double emb_volume = 0.0;
  for (std::size_t q = 0; q < pts.size(); ++q)
    if (blocks[q / gp] == emb_block_) emb_volume += gauss_volume_[q];
  sum.values.emplace_back("embankment_volume_m3", emb_volume);
  sum.values.emplace_back("plastic_strain_threshold", threshold);
  std::string notes = notes_;
  if (coupled_ && coupled_->interface().stats().unconverged > 0) {
    notes += fmt::format(
        "interface: {} sphere-face closest-point solves did not converge (faces folded by "
        "large FE deformation; those contacts used the nearest point found); ",
        coupled_->interface().stats().unconverged);
  }
  // After what the run loop noted (a failure's message comes first).
  sum.notes = sum.notes.empty() ? notes : sum.notes + (notes.empty() ? "" : "; " + notes);
  // The bed and its seating.
  sum.texts.emplace_back("bed_pour_at_rest", bed_settled_ ? "yes" : "no: " + bed_rest_failures_);
  sum.texts.emplace_back(
      "bed_at_rest_before_loading",
      seat_rest_.at_rest(rest_criteria()) ? "yes" : "no: " + seat_rest_.failures(rest_criteria()));
  sum.values.emplace_back("bed_core_porosity", bed_porosity_);
  if (crib_bed()) sum.values.emplace_back("bed_crib_porosity", crib_porosity_);
  sum.values.emplace_back("bed_coordination_number", seat_coordination_);
  sum.values.emplace_back("seat_time_s", seat_time_);
  sum.values.emplace_back("seat_kinetic_energy_ratio", seat_rest_.kinetic_energy_ratio);
  sum.values.emplace_back("seat_unbalanced_force_ratio", seat_rest_.unbalanced_force_ratio);
  sum.values.emplace_back("seat_fastest_clump_m_s", seat_rest_.max_speed);
  sum.values.emplace_back("seat_reaction_error", seat_rest_.reaction_error());
  sum.values.emplace_back("stones_lost", static_cast<double>(stones_outside_bed()));
  // The load chain and the bearing check.
  if (s_.slice_load) {
    sum.values.emplace_back("wheel_load_n", s_.slice_load->wheel_load);
    sum.values.emplace_back("distribution_factor", s_.slice_load->distribution_factor);
    sum.values.emplace_back("rail_seat_load_n", s_.slice_load->rail_seat_load);
  }
  sum.values.emplace_back("slice_peak_load_n", peak_load());
  sum.values.emplace_back("sleeper_preload_n", preload_);
  const BearingCheck bc = track_bearing_check(s_, pack_mass_);
  sum.values.emplace_back("embankment_top_traffic_pressure_pa", bc.traffic_pressure);
  sum.values.emplace_back("embankment_top_dead_pressure_pa", bc.dead_pressure);
  sum.values.emplace_back("embankment_limit_pressure_pa", bc.limit_pressure);
  sum.values.emplace_back("bearing_ratio", bc.ratio());
  const c::RayleighDamping rd = rayleigh_damping();
  sum.values.emplace_back("rayleigh_alpha_1_s", rd.mass);
  sum.values.emplace_back("rayleigh_beta_s", rd.stiffness);
  // Per-cycle settlement of each observation point, and where they are.
  std::vector<double> ox;
  for (const auto& p : s_.observation_points) ox.push_back(p.x());
  sum.series.emplace_back("observation_x_m", ox);
  // The section's outlines, for the figures.
  std::vector<double> bal;
  for (const auto& p : region().profile) bal.insert(bal.end(), {p.x(), p.y()});
  sum.series.emplace_back("ballast_profile_xz_m", bal);
  const double fl = s_.geometry.foundation_length;
  const double fh = s_.geometry.foundation_height;
  const double eb = s_.geometry.embankment_bottom_width;
  const double et = s_.geometry.embankment_top_width;
  const double L = s_.sleeper.length, H = s_.sleeper.height;
  const double xc = 0.5 * fl;
  // A half section's outlines end at its symmetry plane x = xc, as its mesh
  // and its bed do (the sleeper drawn to x = xc + L / 2 stood over nothing).
  const double x_end = half_section() ? xc : fl;
  sum.series.emplace_back(
      "embankment_profile_xz_m",
      half_section()
          ? std::vector<double>{0.5 * (fl - eb), fh, xc, fh, xc, emb_top_z_, 0.5 * (fl - et),
                                emb_top_z_}
          : std::vector<double>{0.5 * (fl - eb), fh, 0.5 * (fl + eb), fh, 0.5 * (fl + et),
                                emb_top_z_, 0.5 * (fl - et), emb_top_z_});
  sum.series.emplace_back("foundation_box_xz_m", std::vector<double>{0.0, 0.0, x_end, fh});
  sum.series.emplace_back(
      "sleeper_box_xz_m",
      std::vector<double>{xc - 0.5 * L, sleeper_z0_ - 0.5 * H, half_section() ? xc : xc + 0.5 * L,
                          sleeper_z0_ + 0.5 * H});
  for (std::size_t i = 0; i < per_cycle_obs_.size(); ++i)
    sum.series.emplace_back(observation_name(i) + "_settlement_m", per_cycle_obs_[i]);
  if (rail_) {
    // The section's result the slice has to assume: each rail seat's largest
    // force over the loaded stage as a share of the wheel load, against the
    // load rule's distribution factor.
    std::vector<double> share;
    for (const double f : impulses_.max_seat_force) share.push_back(f / rail_wheel_load());
    sum.series.emplace_back("rail_seat_peak_share", share);
    sum.values.emplace_back("middle_rail_seat_peak_share",
                            share[static_cast<std::size_t>(sleeper_index_in_section())]);
    std::vector<double> settled;
    for (std::size_t j = 0; j < sleepers_.size(); ++j)
      settled.push_back(sleeper_z0s_[j] - sleepers_[j]->pose().position.z());
    sum.series.emplace_back("sleeper_settlements_m", settled);
    // The track the extension continues: the probe's, or the load rule's.
    const TrainParameters& tp = s_.load_parameters.train;
    const double k_track = extension_track_modulus();
    sum.values.emplace_back("extension_track_modulus_n_m2", k_track);
    sum.values.emplace_back("extension_seats_per_end", rail_->layout().end_seats);
    sum.values.emplace_back(
        "extension_distribution_factor",
        0.5 * beam_wavenumber(tp.rail_bending_stiffness, k_track) * tp.sleeper_spacing);
    if (end_support_k_ > 0.0) {
      sum.values.emplace_back("probe_support_stiffness_loading_n_m", probe_k_load_);
      sum.values.emplace_back("probe_support_stiffness_unloading_n_m", probe_k_unload_);
    }
    sum.files.emplace_back("rail deflection line per frame", "rail_*.csv");
    sum.files.emplace_back("embankment top stress per frame", "embankment_top_*.csv");
  }
  sum.files.emplace_back("settlement per cycle", "cycles.csv");
  sum.files.emplace_back("particles (ParaView)", "particles.pvd");
  sum.files.emplace_back("force chains (ParaView)", "force_chains.pvd");
  sum.files.emplace_back("substructure (ParaView)", "substructure.pvd");
}

}  // namespace trackbed::app::detail
