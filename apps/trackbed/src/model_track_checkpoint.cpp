// The track model's checkpoint: saving and restoring its state and frame lists.
#include "model_track.hpp"
#include "trackbed/app/run_control.hpp"

#include <fmt/format.h>

#include <sstream>
#include <stdexcept>

namespace trackbed::app::detail {

void TrackSimulation::save(Checkpoint& ck) const {
  std::ostringstream dem(std::ios::binary), fe(std::ios::binary);
  engine_.save(dem);
  newmark_->write(fe);
  ck.sections["dem"] = dem.str();
  ck.sections["fe"] = fe.str();
  std::ostringstream drv(std::ios::binary);
  coupled_->save(drv);
  ck.sections["coupling"] = drv.str();
  ByteWriter w;
  w.put_vector(per_cycle_sleeper_);
  w.put_vector(per_cycle_emb_);
  w.put_vector(per_cycle_fdn_);
  w.put(max_ballast_);
  w.put(max_emb_);
  w.put(max_fdn_);
  w.put(max_top_);
  w.put<std::uint64_t>(per_cycle_obs_.size());
  for (const auto& v : per_cycle_obs_) w.put_vector(v);
  w.put(interface_impulse_z_);
  w.put(impulses_.load_impulse_z);
  w.put(impulses_.wall_impulse_z);
  ck.sections["track"] = w.bytes();
  // The seating's results (a resume does not seat again: prepare_to_resume()).
  ByteWriter st;
  st.put(t_load0_);
  st.put(seat_time_);
  st.put(sleeper_z0_);
  st.put(steps_before_load_);
  st.put(top_stress_zero_);
  st.put(seat_coordination_);
  st.put_vector(obs_zero_);
  st.put_vector(ref_szz_);
  st.put(seat_rest_.kinetic_energy_ratio);
  st.put(seat_rest_.unbalanced_force_ratio);
  st.put(seat_rest_.max_speed);
  st.put(seat_rest_.fastest_clump);
  for (int k = 0; k < 3; ++k) st.put(seat_rest_.fastest_position[k]);
  st.put(seat_rest_.support_reaction);
  st.put(seat_rest_.supported_load);
  st.put_string(notes_);
  ck.sections["seat"] = st.bytes();
  if (rail_) {
    // The section: the rail's state, the sleepers' zeros and seat-force maxima.
    std::ostringstream rail(std::ios::binary);
    rail_->save_state(rail);
    ByteWriter sw;
    sw.put_string(rail.str());
    sw.put_vector(sleeper_z0s_);
    sw.put_vector(impulses_.max_seat_force);
    sw.put_vector(grid_zero_);
    sw.put(impulses_.end_seat_impulse);
    sw.put(end_ground_);
    sw.put(end_ground_rate_);
    sw.put<std::uint64_t>(per_cycle_sleepers_.size());
    for (const auto& v : per_cycle_sleepers_) sw.put_vector(v);
    ck.sections["rail"] = sw.bytes();
    // The probe's stiffnesses, which lay_rail needs before the rail's state.
    ByteWriter pw;
    pw.put(probe_force_);
    pw.put(probe_k_load_);
    pw.put(probe_k_unload_);
    pw.put(end_support_k_);
    pw.put(plastic_before_loading_);
    ck.sections["probe"] = pw.bytes();
  }
}

void TrackSimulation::load(const Checkpoint& ck) {
  // A section's rail adds its pads to the sleepers, whose states the engine
  // then restores: laid first (on the poses it then overwrites).
  if (is_section()) {
    if (!ck.sections.contains("rail") || !ck.sections.contains("seat"))
      throw std::runtime_error(
          "resume: the checkpoint holds no rail state, which a track section (section.sleepers "
          "> 1) needs; it was written by a slice or before the rail was laid: run without "
          "--resume");
    if (ck.sections.contains("probe")) {
      ByteReader pr(ck.section("probe"));
      probe_force_ = pr.get<double>();
      probe_k_load_ = pr.get<double>();
      probe_k_unload_ = pr.get<double>();
      end_support_k_ = pr.get<double>();
      plastic_before_loading_ = pr.get<double>();
    }
    if (!rail_) lay_rail();
  }
  std::istringstream dem(ck.section("dem"), std::ios::binary),
      fe(ck.section("fe"), std::ios::binary);
  // The engine restores its boundaries too, the FE-surface interface included
  // (both FE states, the running window, the last hand-off).
  engine_.load(dem);
  newmark_->read(fe);
  std::istringstream drv(ck.section("coupling"), std::ios::binary);
  coupled_->load(drv);
  ByteReader r(ck.section("track"));
  per_cycle_sleeper_ = r.get_vector<double>();
  per_cycle_emb_ = r.get_vector<double>();
  per_cycle_fdn_ = r.get_vector<double>();
  max_ballast_ = r.get<double>();
  max_emb_ = r.get<double>();
  max_fdn_ = r.get<double>();
  max_top_ = r.get<double>();
  per_cycle_obs_.resize(r.get<std::uint64_t>());
  for (auto& v : per_cycle_obs_) v = r.get_vector<double>();
  interface_impulse_z_ = r.get<double>();
  impulses_.load_impulse_z = r.get<double>();
  impulses_.wall_impulse_z = r.get<double>();
  if (ck.sections.contains("seat")) {
    ByteReader st(ck.section("seat"));
    t_load0_ = st.get<double>();
    seat_time_ = st.get<double>();
    sleeper_z0_ = st.get<double>();
    steps_before_load_ = st.get<std::int64_t>();
    top_stress_zero_ = st.get<double>();
    seat_coordination_ = st.get<double>();
    obs_zero_ = st.get_vector<double>();
    ref_szz_ = st.get_vector<double>();
    seat_rest_.kinetic_energy_ratio = st.get<double>();
    seat_rest_.unbalanced_force_ratio = st.get<double>();
    seat_rest_.max_speed = st.get<double>();
    seat_rest_.fastest_clump = st.get<int>();
    for (int k = 0; k < 3; ++k) seat_rest_.fastest_position[k] = st.get<double>();
    seat_rest_.support_reaction = st.get<double>();
    seat_rest_.supported_load = st.get<double>();
    notes_ = st.get_string();
    if (obs_zero_.size() != obs_.size() || ref_szz_.size() != model_->material_points().size()) {
      throw std::runtime_error(fmt::format(
          "resume: the checkpoint's seating holds {} observation points and {} Gauss points, "
          "the model {} and {}; it was written for another mesh or Gauss rule (mesh.integration): "
          "run without --resume",
          obs_zero_.size(), ref_szz_.size(), obs_.size(), model_->material_points().size()));
    }
  }
  if (is_section()) {
    ByteReader sr(ck.section("rail"));
    std::istringstream rail(sr.get_string(), std::ios::binary);
    rail_->load_state(rail);
    sleeper_z0s_ = sr.get_vector<double>();
    impulses_.max_seat_force = sr.get_vector<double>();
    grid_zero_ = sr.get_vector<double>();
    impulses_.end_seat_impulse = sr.get<double>();
    end_ground_ = sr.get<double>();
    end_ground_rate_ = sr.get<double>();
    rail_->set_end_ground(end_ground_, end_ground_rate_);
    per_cycle_sleepers_.resize(sr.get<std::uint64_t>());
    for (auto& v : per_cycle_sleepers_) v = sr.get_vector<double>();
  }
  write_cycles_csv();
}

void TrackSimulation::restore_frames(std::int64_t frames) {
  const auto n = static_cast<std::size_t>(frames);
  particles_pvd_.restore(n);
  if (s_.output.force_chains) chains_pvd_.restore(n);
  fe_pvd_.restore(n);
}

}  // namespace trackbed::app::detail
