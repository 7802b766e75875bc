// The coupled ballasted-track model of DESIGN.md §6: clump templates, the FE
// substructure with its geostatic state, the ballast poured and settled on
// the embankment (cached), the sleeper seated, then the cyclic load, with the
// DEM and FE sides subcycled through the coupling library (DESIGN.md §5).
#include "dem_common.hpp"
#include "fe_material.hpp"
#include "model_kinds.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/continuum/face_set_surface.hpp>
#include <trackbed/continuum/hex20.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/newmark.hpp>
#include <trackbed/continuum/static_solver.hpp>
#include <trackbed/continuum/vtu.hpp>
#include <trackbed/coupling/fe_surface_boundary.hpp>
#include <trackbed/coupling/subcycling.hpp>
#include <trackbed/coupling/substep_limit.hpp>
#include <trackbed/granular/ballast_pack.hpp>
#include <trackbed/granular/gradation.hpp>
#include <trackbed/granular/rest.hpp>
#include <trackbed/granular/spatial_order.hpp>
#include <trackbed/granular/template_library.hpp>
#include <trackbed/granular/walls.hpp>

#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <numbers>
#include <sstream>

namespace trackbed::app::detail {

namespace {

namespace g = trackbed::granular;
namespace c = trackbed::continuum;
namespace cp = trackbed::coupling;
constexpr double kG = 9.81;

/// The DEM engine as a subdomain of the subcycling driver.
class DemSide final : public cp::TimeSteppingSubdomain {
 public:
  /// `load_z(t)`: the vertical load on the sleeper at DEM time t [N], whose
  /// impulse is booked per step (as the engine applies it, at t_n + dt).
  DemSide(g::Engine& e, std::function<double(double)> load_z) : e_(e), load_z_(std::move(load_z)) {}
  [[nodiscard]] std::string name() const override { return "dem"; }
  [[nodiscard]] double time() const override { return e_.time(); }
  void advance(double dt) override {
    const auto t0 = std::chrono::steady_clock::now();
    e_.step(1);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    load_impulse_z_ += load_z_(e_.time()) * dt;
    for (const int b : walls) wall_impulse_z_ += e_.boundary(b).force().z() * dt;
  }
  /// Impulse of the sleeper load since the start [N s].
  [[nodiscard]] double load_impulse_z() const { return load_impulse_z_; }
  double load_impulse_z_ = 0.0;
  /// Boundaries whose vertical impulse is booked (the held shoulders).
  std::vector<int> walls;
  /// Vertical impulse of the spheres on `walls` since the start [N s].
  double wall_impulse_z_ = 0.0;
  /// Wall time in DEM steps (the FE interface included) since construction [s].
  double seconds = 0.0;

 private:
  g::Engine& e_;
  std::function<double(double)> load_z_;
};

/// The Newmark solver as a subdomain of the subcycling driver.
class FeSide final : public cp::TimeSteppingSubdomain {
 public:
  explicit FeSide(c::Newmark& n) : n_(n) {}
  [[nodiscard]] std::string name() const override { return "fe"; }
  [[nodiscard]] double time() const override { return n_.time(); }
  void advance(double dt) override {
    const auto t0 = std::chrono::steady_clock::now();
    n_.step(dt);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  /// Wall time in Newmark steps since construction [s].
  double seconds = 0.0;

 private:
  c::Newmark& n_;
};

/// A point of the FE mesh located once (element, natural coordinates).
struct Located {
  std::int32_t element = -1;
  Eigen::Vector3d natural = Eigen::Vector3d::Zero();
};

class TrackSimulation final : public Simulation {
 public:
  TrackSimulation(const Scenario& s, const SimulationContext& ctx)
      : s_(s),
        ctx_(ctx),
        particles_pvd_(ctx.out_dir / "particles.pvd"),
        chains_pvd_(ctx.out_dir / "force_chains.pvd"),
        fe_pvd_(ctx.out_dir / "substructure.pvd") {}

  void prepare(ProgressLine& progress) override {
    if (s_.slice_load) spdlog::info("{}", s_.slice_load->describe());
    const BearingCheck bc = track_bearing_check(s_);
    if (bc.ratio() > 1.0) {
      spdlog::warn("{}", bc.describe());
      notes_ += fmt::format(
          "the peak load is {:.2f} x the embankment's estimated bearing capacity; ", bc.ratio());
    }
    build_templates(progress);
    build_fe(progress);
    pack(progress);
    build_coupled();
    seat(progress);
  }

  void advance_to(double t) override {
    const double target = t_load0_ + t;
    while (driver_->time() < target - 0.5 * driver_->fe_time_step()) {
      const auto& rep = driver_->step();
      interface_impulse_z_ += rep.applied.force.z() * rep.applied.window;
      if (stop_requested()) break;
    }
    track_stress();  // the largest stresses over every sample, not only the frames
  }
  [[nodiscard]] double time() const override { return newmark_->time() - t_load0_; }
  [[nodiscard]] double time_step() const override { return driver_->fe_time_step(); }

  [[nodiscard]] std::vector<std::string> columns() const override {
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
    return c;
  }

  void sample(std::vector<double>& row) const override {
    row.clear();
    const auto e = engine_.energies();
    const auto contacts = engine_.contacts();
    const double load = s_.load->force(std::max(0.0, time()));
    const auto& pose = sleeper_->pose();
    const Eigen::VectorXd r = newmark_->reactions();
    double rz = 0.0;
    for (Eigen::Index i = 2; i < r.size(); i += 3) rz += r[i];
    row.insert(
        row.end(),
        {time(), load, sleeper_z0_ - pose.position.z(), -pose.velocity.z(), -sleeper_->force().z(),
         interface_->force().z(), e.kinetic_translational + e.kinetic_rotational,
         static_cast<double>(contacts.size()), engine_.coordination_number(), rz});
    const Eigen::VectorXd& u = newmark_->displacement();
    const auto& mesh = model_->mesh();
    for (const auto& p : obs_) {
      const auto n = c::hex20::shape(p.natural.x(), p.natural.y(), p.natural.z());
      double uz = 0.0;
      for (int k = 0; k < 20; ++k) {
        uz +=
            n[static_cast<std::size_t>(k)] *
            u[3 * mesh.elements[static_cast<std::size_t>(p.element)][static_cast<std::size_t>(k)] +
              2];
      }
      row.push_back(-uz - (obs_zero_.empty() ? 0.0 : obs_zero_[row.size() - 10]));
    }
    // Momentum bookkeeping of the DEM side (ballast + sleeper): between two
    // rows, the change of its vertical momentum equals the impulse of gravity,
    // of the sleeper load and of the embankment's reaction (the y-walls are
    // frictionless): the end-to-end test checks it.
    double pz = sleeper_mass_ * pose.velocity.z();
    const auto cv = engine_.clump_velocities();
    for (std::size_t k = 0; k < cv.size(); ++k) pz += clump_mass_[k] * cv[k].z();
    row.insert(row.end(),
               {interface_impulse_z_, dem_side_->load_impulse_z(), pz, dem_side_->wall_impulse_z_});
  }

  void write_frame(int frame) override {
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
      fe +=
          fmt::format("{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", gauss_xyz_[q].x(), gauss_xyz_[q].z(),
                      pts[q].stress[2], pts[q].stress[2] - ref_szz_[q], pts[q].eq_plastic_strain);
    }
    write_file_atomic(ctx_.out_dir / fmt::format("substructure_{:06d}.csv", frame), fe);
    frame_times_.push_back(time());
    track_stress();
  }

  void check_health() const override {
    const auto e = engine_.energies();
    const double ke = e.kinetic_translational + e.kinetic_rotational;
    bool finite = std::isfinite(ke) && newmark_->displacement().allFinite() &&
                  sleeper_->pose().position.allFinite();
    // Work bound: the pack's potential energy scale plus the work the load can do.
    const double bound = pack_mass_ * kG * 0.5 + load_work_bound_;
    BlowupGuard guard;
    guard.max_overlap_ratio = 0.25;
    guard.check(time(), ke, bound, max_overlap_ratio(engine_, engine_.contacts()), finite);
    check_stones_in_model();
    check_bearing();
  }

  /// Settlement of observation point i since seating [m] (positive down).
  [[nodiscard]] double observation_settlement(std::size_t i) const {
    const auto& p = obs_[i];
    const auto n = c::hex20::shape(p.natural.x(), p.natural.y(), p.natural.z());
    const auto& el = model_->mesh().elements[static_cast<std::size_t>(p.element)];
    double uz = 0.0;
    for (int k = 0; k < 20; ++k)
      uz += n[static_cast<std::size_t>(k)] *
            newmark_->displacement()[3 * el[static_cast<std::size_t>(k)] + 2];
    return -uz - (obs_zero_.empty() ? 0.0 : obs_zero_[i]);
  }

  /// z of the undeformed FE surface under x [m]: the embankment top, its
  /// slopes, the foundation top beside them.
  [[nodiscard]] double surface_z(double x) const {
    const Section& g = section_;  // read once from the scenario: called per clump
    const double dx = std::abs(x - 0.5 * g.foundation_length);  // from the centre line
    if (dx <= 0.5 * g.embankment_top) return g.foundation_height + g.embankment_height;
    if (dx >= 0.5 * g.embankment_bottom) return g.foundation_height;
    return g.foundation_height + g.embankment_height * (0.5 * g.embankment_bottom - dx) /
                                     (0.5 * (g.embankment_bottom - g.embankment_top));
  }

  /// Clumps whose centre lies outside the bed's region: the ballast
  /// trapezoid grown by the largest stone's bounding radius (a stone that
  /// rolled off a shoulder or was pushed out).
  [[nodiscard]] int stones_outside_bed() const {
    const g::PackRegion r = region();
    int n = 0;
    for (const auto& x : engine_.clump_positions()) {
      bool inside = true;
      for (std::size_t i = 0; i < r.profile.size() && inside; ++i) {
        const Eigen::Vector2d a = r.profile[i], b = r.profile[(i + 1) % r.profile.size()];
        const Eigen::Vector2d e = (b - a).normalized();
        // Signed distance to the left (inside) of the edge.
        const double d = e.x() * (x.z() - a.y()) - e.y() * (x.x() - a.x());
        inside = d >= -r_bound_;
      }
      n += inside ? 0 : 1;
    }
    return n;
  }

  // A stone outside the model (below the FE surface it stands on, outside
  // the slice, thrown far above the bed) is an error: the DEM would go on
  // without it.
  void check_stones_in_model() const {
    const double fl = s_.number("geometry.foundation_length");
    const double w = s_.number("geometry.slice_width");
    const double ceiling =
        emb_top_z_ + s_.number("geometry.ballast_height") + s_.number("sleeper.height") + 0.5;
    const auto xs = engine_.clump_positions();
    for (std::size_t k = 0; k < xs.size(); ++k) {
      const Eigen::Vector3d& x = xs[k];
      std::string where;
      if (x.x() < 0.0 || x.x() > fl) {
        where = fmt::format("beyond the foundation's ends x = 0 / {} m", fl);
      } else if (x.y() < -r_bound_ || x.y() > w + r_bound_) {
        where = fmt::format("outside the slice 0 <= y <= {} m", w);
      } else if (x.z() < surface_z(x.x()) - r_bound_) {
        where = fmt::format("below the FE surface (z = {:.4f} m there)", surface_z(x.x()));
      } else if (x.z() > ceiling) {
        where = fmt::format("above z = {:.3f} m, far over the bed", ceiling);
      }
      if (where.empty()) continue;
      throw std::runtime_error(fmt::format(
          "stone {} (the `clump` field of particles_*.vtp) left the model at t = {:.6g} s: its "
          "centre ({:.4f}, {:.4f}, {:.4f}) m lies {}. Every surface a stone can reach must be a "
          "DEM boundary: keep ballast.shoulders = \"held\", or check the FE mesh's face set "
          "'{}' and the time step (time.dem_dt_factor)",
          k, time(), x.x(), x.y(), x.z(), where, support_set_));
    }
  }

  // Bearing failure: the embankment top settles far beyond any elastic
  // settlement (10 % of its height; the elastic one is ~p H / E, a fraction
  // of a millimetre) or the sleeper sinks half the ballast layer.
  void check_bearing() const {
    if (obs_zero_.empty()) return;  // not seated yet
    const double eh = s_.number("geometry.embankment_height");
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
    const double bh = s_.number("geometry.ballast_height");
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

  void save(Checkpoint& ck) const override {
    std::ostringstream dem(std::ios::binary), fe(std::ios::binary);
    engine_.save(dem);
    newmark_->write(fe);
    ck.sections["dem"] = dem.str();
    ck.sections["fe"] = fe.str();
    std::ostringstream drv(std::ios::binary);
    driver_->save(drv);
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
    w.put(dem_side_->load_impulse_z_);
    w.put(dem_side_->wall_impulse_z_);
    ck.sections["track"] = w.bytes();
  }
  void load(const Checkpoint& ck) override {
    std::istringstream dem(ck.section("dem"), std::ios::binary),
        fe(ck.section("fe"), std::ios::binary);
    // The engine restores its boundaries too, the FE-surface interface included
    // (both FE states, the running window, the last hand-off).
    engine_.load(dem);
    newmark_->read(fe);
    std::istringstream drv(ck.section("coupling"), std::ios::binary);
    driver_->load(drv);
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
    dem_side_->load_impulse_z_ = r.get<double>();
    dem_side_->wall_impulse_z_ = r.get<double>();
    write_cycles_csv();
  }
  void restore_frames(std::int64_t frames) override {
    const auto n = static_cast<std::size_t>(frames);
    particles_pvd_.restore(n);
    if (s_.output.force_chains) chains_pvd_.restore(n);
    fe_pvd_.restore(n);
  }

  void end_cycle(int) override {
    per_cycle_sleeper_.push_back(sleeper_z0_ - sleeper_->pose().position.z());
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

  /// Observation column name i: embankmentK / foundationK.
  [[nodiscard]] static std::string observation_name(std::size_t i) {
    return fmt::format("{}{}", i < 6 ? "embankment" : "foundation", i % 6 + 1);
  }

  // cycles.csv: the settlement at the end of every cycle, sleeper and each
  // observation point (written whole each cycle: a resume rewrites it from
  // the checkpointed values).
  void write_cycles_csv() const {
    std::string t = "cycle,sleeper_settlement_m";
    for (std::size_t i = 0; i < obs_.size(); ++i)
      t += fmt::format(",{}_settlement_m", observation_name(i));
    t += "\n";
    for (std::size_t c = 0; c < per_cycle_sleeper_.size(); ++c) {
      t += fmt::format("{},{:.17g}", c + 1, per_cycle_sleeper_[c]);
      for (std::size_t i = 0; i < obs_.size(); ++i)
        t += fmt::format(",{:.17g}", c < per_cycle_obs_.at(i).size() ? per_cycle_obs_[i][c] : NAN);
      t += "\n";
    }
    write_file_atomic(ctx_.out_dir / "cycles.csv", t);
  }

  void summarize(RunSummary& sum) const override {
    sum.spheres = engine_.sphere_count();
    sum.clumps = engine_.clump_count();
    sum.dem_mass_kg = pack_mass_;
    sum.elements = model_->mesh().elements.size();
    sum.dem_steps = static_cast<std::uint64_t>(engine_.step_count());
    sum.fe_steps = driver_->step_count();
    sum.dem_dt_s = engine_.time_step();
    sum.time_split_s = {{"dem (with the FE interface)", dem_side_->seconds},
                        {"fe", fe_side_->seconds}};
    sum.sleeper_settlement_m = per_cycle_sleeper_;
    sum.embankment_settlement_m = per_cycle_emb_;
    sum.foundation_settlement_m = per_cycle_fdn_;
    // Each the largest over every time-series sample and frame of the loaded stage.
    sum.max_stress_pa = {
        {"ballast: mean vertical stress under the sleeper (contact force / footprint)",
         max_ballast_},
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
    const double threshold = s_.number("output.plastic_strain_threshold");
    double vol = 0.0, depth = 0.0, yielded = 0.0;
    const auto& pts = model_->material_points();
    const auto& blocks = model_->mesh().element_block;
    const auto gp = static_cast<std::size_t>(model_->gauss_points_per_element());
    for (std::size_t q = 0; q < pts.size(); ++q) {
      if (blocks[q / gp] != emb_block_) continue;  // the embankment's plastic zone only
      if (pts[q].eq_plastic_strain > 0.0) yielded += gauss_volume_[q];
      if (pts[q].eq_plastic_strain > threshold) {
        vol += gauss_volume_[q];
        depth = std::max(depth, emb_top_z_ - gauss_xyz_[q].z());
      }
    }
    sum.plastic_zone_volume_m3 = vol;
    sum.plastic_zone_depth_m = depth;
    sum.values.emplace_back("yielded_volume_m3", yielded);
    double emb_volume = 0.0;
    for (std::size_t q = 0; q < pts.size(); ++q)
      if (blocks[q / gp] == emb_block_) emb_volume += gauss_volume_[q];
    sum.values.emplace_back("embankment_volume_m3", emb_volume);
    sum.values.emplace_back("plastic_strain_threshold", threshold);
    std::string notes = notes_;
    if (interface_ && interface_->stats().unconverged > 0) {
      notes += fmt::format(
          "interface: {} sphere-face closest-point solves did not converge (faces folded by "
          "large FE deformation; those contacts used the nearest point found); ",
          interface_->stats().unconverged);
    }
    // After what the run loop noted (a failure's message comes first).
    sum.notes = sum.notes.empty() ? notes : sum.notes + (notes.empty() ? "" : "; " + notes);
    // The bed and its seating.
    sum.texts.emplace_back("bed_pour_at_rest", bed_settled_ ? "yes" : "no: " + bed_rest_failures_);
    sum.texts.emplace_back("bed_at_rest_before_loading",
                           seat_rest_.at_rest(rest_criteria())
                               ? "yes"
                               : "no: " + seat_rest_.failures(rest_criteria()));
    sum.values.emplace_back("bed_core_porosity", bed_porosity_);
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
    const double fl = s_.number("geometry.foundation_length");
    const double fh = s_.number("geometry.foundation_height");
    const double eb = s_.number("geometry.embankment_bottom_width");
    const double et = s_.number("geometry.embankment_top_width");
    sum.series.emplace_back(
        "embankment_profile_xz_m",
        std::vector<double>{0.5 * (fl - eb), fh, 0.5 * (fl + eb), fh, 0.5 * (fl + et), emb_top_z_,
                            0.5 * (fl - et), emb_top_z_});
    sum.series.emplace_back("foundation_box_xz_m", std::vector<double>{0.0, 0.0, fl, fh});
    const double L = s_.number("sleeper.length"), H = s_.number("sleeper.height");
    const double xc = 0.5 * fl;
    sum.series.emplace_back("sleeper_box_xz_m",
                            std::vector<double>{xc - 0.5 * L, sleeper_z0_ - 0.5 * H, xc + 0.5 * L,
                                                sleeper_z0_ + 0.5 * H});
    for (std::size_t i = 0; i < per_cycle_obs_.size(); ++i)
      sum.series.emplace_back(observation_name(i) + "_settlement_m", per_cycle_obs_[i]);
    sum.files.emplace_back("settlement per cycle", "cycles.csv");
    sum.files.emplace_back("particles (ParaView)", "particles.pvd");
    sum.files.emplace_back("force chains (ParaView)", "force_chains.pvd");
    sum.files.emplace_back("substructure (ParaView)", "substructure.pvd");
  }
  [[nodiscard]] double sphere_steps() const override {
    return static_cast<double>(engine_.step_count() - steps_before_load_) *
           static_cast<double>(engine_.sphere_count());
  }
  [[nodiscard]] std::string stage() const override { return "cyclic load"; }

 private:
  std::string cache_key(const std::string& what, const std::string& text) const {
    return fmt::format("{}_{:08x}", what, crc32(text));
  }

  g::SieveGradation gradation() const { return track_gradation(s_); }

  void build_templates(ProgressLine&) {
    std::ostringstream key;
    key << s_.integer("ballast.template_count") << ' ' << s_.integer("ballast.spheres_per_clump")
        << ' ' << s_.number("ballast.elongation") << ' ' << s_.number("ballast.flatness") << ' '
        << s_.number("ballast.size_factor") << ' ' << s_.seed
        << " growth-2";  // the generator's version: new shapes never reuse old caches
    const g::SieveGradation grading = gradation();
    for (double v : grading.sieve()) key << ' ' << v;
    for (double v : grading.passing()) key << ' ' << v;
    const auto path = ctx_.cache_dir / (cache_key("templates", key.str()) + ".txt");
    if (s_.boolean("ballast.cache") && std::filesystem::exists(path)) {
      library_ = g::TemplateLibrary::load(path.string());
      spdlog::info("stage templates: {} clump shapes from the cache {}", library_.shapes.size(),
                   path.string());
      return;
    }
    library_ = generate_track_templates(s_);  // the library `trackbed check` estimates from
    library_.save(path.string());
    spdlog::info(
        "stage templates: generated {} clump shapes ({:.2f} spheres each, mean sphere "
        "diameter {:.4f} m), cached in {}",
        library_.shapes.size(), library_.mean_spheres(), library_.mean_sphere_diameter(),
        path.string());
  }

  void build_fe(ProgressLine&) {
    c::Mesh mesh = build_track_mesh(s_);
    std::vector<c::Region> regions(mesh.block_names.size());
    for (std::size_t b = 0; b < mesh.block_names.size(); ++b) {
      const Material& m = s_.material(mesh.block_names[b]);
      regions[b] = c::Region{fe_material(m), m.density};
    }
    model_ = std::make_unique<c::Model>(std::move(mesh), regions);
    apply_boundary_conditions(s_, *model_, "bottom");
    gravity_ = c::geostatic_initialize(*model_, Eigen::Vector3d(0, 0, -kG), 2);
    geo_szz_.clear();
    for (const auto& p : model_->material_points()) geo_szz_.push_back(p.stress[2]);
    ref_szz_ = geo_szz_;
    gauss_xyz_ = model_->gauss_point_positions();
    gauss_volume_ = model_->gauss_point_volumes();  // weight x |J|: the plastic-zone volume
    mid_y_ = 0.5 * s_.number("geometry.slice_width");
    gauss_band_ = 0.5 * s_.number("geometry.slice_width");
    emb_block_ = static_cast<int>(std::find(model_->mesh().block_names.begin(),
                                            model_->mesh().block_names.end(), "embankment") -
                                  model_->mesh().block_names.begin());
    emb_top_z_ = s_.number("geometry.foundation_height") + s_.number("geometry.embankment_height");
    section_ = {s_.number("geometry.foundation_length"), s_.number("geometry.foundation_height"),
                s_.number("geometry.embankment_bottom_width"),
                s_.number("geometry.embankment_top_width"),
                s_.number("geometry.embankment_height")};
    c::DynamicOptions opt;
    opt.newton.modified = true;  // reuse the elastic factorisation (one per step size)
    // The DEM window's average force acts over the whole FE step (impulse
    // preserving, DESIGN.md §5); with the end-of-step sampling the coupling
    // would pass 2 F_avg - f_n, whose values alternate about F_avg and bias any
    // sampled reaction.
    opt.extra_force_sampling = c::ExtraForceSampling::HeldConstant;
    // The FE load is the DEM's sub-step average, noisy at the 1e-3 level: a
    // residual of 1e-6 of the force scale is accurate far beyond it, and spares
    // the modified Newton's slow linear tail on yielding steps.
    opt.newton.residual_tolerance = 1e-6;
    opt.newton.energy_tolerance = 1e-12;
    opt.newton.max_iterations = 60;
    opt.damping = rayleigh_damping();
    newmark_ = std::make_unique<c::Newmark>(*model_, opt);
    const Eigen::VectorXd fg = gravity_;
    newmark_->set_load([fg](double, Eigen::VectorXd& f) { f += fg; });
    newmark_->initialize(0.0);
    // Every FE surface a stone can reach is a DEM boundary: with held shoulders
    // the embankment top alone (the side walls close the bed), with free ones
    // also the embankment slopes and the foundation top.
    const std::string support = held_shoulders() ? "embankment_top" : "ballast_support";
    if (!model_->mesh().face_sets.contains(support)) {
      throw std::invalid_argument(fmt::format(
          "the FE mesh has no face set '{}', which ballast.shoulders = \"{}\" needs as the DEM "
          "boundary under the ballast; add it to the mesh (a *SURFACE of the top faces{}) or use "
          "mesh.source = \"generated\"",
          support, s_.string("ballast.shoulders"),
          held_shoulders() ? "" : ", the embankment slopes and the foundation top"));
    }
    surface_ = std::make_unique<c::FaceSetSurface>(*newmark_, support);
    support_set_ = support;
    for (const auto& p : s_.observation_points) {
      const auto loc = model_->locate(p);
      if (!loc) {
        throw std::invalid_argument(fmt::format(
            "observation point ({}, {}, {}) m lies outside the FE mesh; fix [observation]", p.x(),
            p.y(), p.z()));
      }
      obs_.push_back({loc->first, loc->second});
    }
    spdlog::info(
        "stage FE: {} hex20 elements, {} nodes, geostatic state set, Rayleigh damping alpha "
        "{:.4g} 1/s, beta {:.4g} s",
        model_->mesh().elements.size(), model_->node_count(), opt.damping.mass,
        opt.damping.stiffness);
  }

  g::BallastPackParams pack_params() const {
    g::BallastPackParams p;
    p.stone = dem_material(s_.material(s_.string("ballast.material")));
    p.boundary_material = dem_material(s_.material("embankment"));
    p.local_damping = s_.number("ballast.local_damping");
    p.max_settle_time = std::max(0.05, s_.number("ballast.settle_duration"));
    p.vibration_time = s_.number("ballast.vibration_duration");
    p.time_step_fraction = s_.time.dem_dt_factor;
    p.seed = s_.seed;
    p.threads = ctx_.threads;
    p.pour_friction = s_.number("ballast.pour_friction");
    p.shoulders = held_shoulders() ? g::Shoulders::Held : g::Shoulders::Free;
    p.rest = rest_criteria();
    return p;
  }

  [[nodiscard]] bool held_shoulders() const { return s_.string("ballast.shoulders") == "held"; }

  [[nodiscard]] g::RestCriteria rest_criteria() const {
    g::RestCriteria r;
    r.kinetic_energy_fraction = s_.number("rest.kinetic_energy");
    r.unbalanced_force_ratio = s_.number("rest.unbalanced_force");
    r.max_speed = s_.number("rest.max_speed");
    r.reaction_tolerance = s_.number("rest.reaction_tolerance");
    r.interval = s_.number("rest.interval");
    return r;
  }

  /// C = alpha M + beta K0 from [damping]: a ratio xi at f1 and f2
  /// (alpha = 2 xi w1 w2 / (w1 + w2), beta = 2 xi / (w1 + w2)), or given.
  [[nodiscard]] c::RayleighDamping rayleigh_damping() const {
    c::RayleighDamping d;
    const auto a = s_.table.at_path("damping.rayleigh_alpha").value<double>();
    const auto b = s_.table.at_path("damping.rayleigh_beta").value<double>();
    if (a || b) {
      d.mass = a.value_or(0.0);
      d.stiffness = b.value_or(0.0);
      return d;
    }
    const double xi = s_.number("damping.ratio");
    const double w1 = 2.0 * std::numbers::pi * s_.number("damping.frequencies[0]");
    const double w2 = 2.0 * std::numbers::pi * s_.number("damping.frequencies[1]");
    d.mass = 2.0 * xi * w1 * w2 / (w1 + w2);
    d.stiffness = 2.0 * xi / (w1 + w2);
    return d;
  }

  /// Mean volume-equivalent stone diameter of the templates [m] (the rest test's d).
  [[nodiscard]] double mean_stone_diameter() const {
    double d = 0.0;
    for (const auto& sh : library_.shapes) d += sh.equivalent_diameter();
    return library_.shapes.empty() ? 0.0 : d / static_cast<double>(library_.shapes.size());
  }

  g::PackRegion region() const {
    const double fl = s_.number("geometry.foundation_length");
    const double bb = s_.number("geometry.ballast_bottom_width");
    auto r = g::PackRegion::trapezoid(
        0.5 * (fl - bb), emb_top_z_, bb, s_.number("geometry.ballast_top_width"),
        s_.number("geometry.ballast_height"), 0.0, s_.number("geometry.slice_width"));
    r.periodic_y = false;
    return r;
  }

  void pack(ProgressLine& progress) {
    // Every input that changes the bed: the shapes, the stone and boundary
    // materials (stiffness, friction, restitution, density), the time step,
    // the pour's controls, the rest test, the region, the thread count (the
    // force sums' order) and the packer's version.
    std::ostringstream key;
    key.precision(17);
    for (const auto& sh : library_.shapes) key << sh.volume << ' ';
    const auto pp = pack_params();
    for (const g::Material& m : {pp.stone, pp.boundary_material}) {
      key << m.density << ' ' << m.youngs_modulus << ' ' << m.poisson_ratio << ' ' << m.friction
          << ' ' << m.restitution << ' ';
    }
    key << pp.local_damping << ' ' << pp.max_settle_time << ' ' << pp.vibration_time << ' '
        << pp.seed << ' ' << pp.time_step_fraction << ' ' << pp.threads << ' ' << pp.pour_friction
        << ' ' << static_cast<int>(pp.shoulders) << ' ' << pp.rest.kinetic_energy_fraction << ' '
        << pp.rest.unbalanced_force_ratio << ' ' << pp.rest.max_speed << ' '
        << pp.rest.reaction_tolerance << ' ' << pp.rest.interval << ' ' << emb_top_z_ << ' '
        << region().volume()
        << " pack-5";  // the packer's version: a changed packing never reuses old beds
    const auto path = ctx_.cache_dir / (cache_key("pack", key.str()) + ".bin");
    if (s_.boolean("ballast.cache") && std::filesystem::exists(path)) {
      std::ifstream in(path, std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      const std::string bytes = ss.str();
      ByteReader r(bytes);
      const auto n = r.get<std::uint64_t>();
      clumps_.resize(n);
      for (auto& cl : clumps_) {
        cl.template_id = r.get<int>();
        for (int k = 0; k < 3; ++k) cl.position[k] = r.get<double>();
        // One read per statement: the order of evaluation of function
        // arguments is unspecified (GCC reads them right to left).
        for (int k = 0; k < 4; ++k) cl.orientation.coeffs()[k] = r.get<double>();
      }
      // The bed's verdict and measures travel with it.
      bed_settled_ = r.get<std::uint8_t>() != 0;
      bed_porosity_ = r.get<double>();
      bed_coordination_ = r.get<double>();
      bed_rest_failures_ = r.get_string();
      spdlog::info("stage pour and settle: {} clumps from the cache {} (core porosity {:.3f}{})",
                   clumps_.size(), path.string(), bed_porosity_,
                   bed_settled_ ? "" : "; the pour had not come to rest: " + bed_rest_failures_);
      note_unsettled_pour();
      return;
    }
    spdlog::info("stage pour and settle: packing the ballast layer (this is cached)");
    auto floor = std::make_shared<g::PlaneWall>(
        "embankment_top_plane", Eigen::Vector3d(0, 0, emb_top_z_), Eigen::Vector3d::UnitZ(), 1);
    // The pour's progress line: its time against the latest it can end (each
    // phase stops early once the rest test holds) and what the test still lacks.
    g::BallastPackParams watched = pp;
    const auto wall0 = std::chrono::steady_clock::now();
    watched.progress = [&progress, wall0](const g::PackProgress& pr) {
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      progress.update("pour", pr.time, pr.time_bound, 0, 0,
                      wall > 0.0 ? static_cast<double>(pr.steps) * pr.spheres / wall : 0.0,
                      fmt::format("phase {}/{} {}{}{}", pr.phase_index, pr.phase_count, pr.phase,
                                  pr.rest.empty() ? "" : "; rest: ", pr.rest),
                      true);
    };
    const g::BallastPack pk = g::pack_ballast(library_, gradation(), region(), floor, watched);
    progress.finish();
    clumps_ = pk.clumps;
    const auto& rep = pk.report;
    bed_settled_ = rep.settled;
    bed_porosity_ = rep.porosity;
    bed_coordination_ = rep.coordination_number;
    bed_rest_failures_ = rep.rest_failures;
    spdlog::info(
        "packed: {} clumps, {} spheres, {:.1f} kg, core porosity {:.3f}, coordination {:.2f}, "
        "at rest {}; {}",
        rep.clumps, rep.spheres, rep.mass, rep.porosity, rep.coordination_number,
        rep.settled ? "yes" : "no (" + rep.rest_failures + ")", rep.rest.describe());
    if (!rep.phases_not_at_rest.empty())
      spdlog::info(
          "pour: the phase(s) {} ended at ballast.settle_duration before the rest test "
          "passed; the final settle decides",
          rep.phases_not_at_rest);
    note_unsettled_pour();
    ByteWriter w;
    w.put<std::uint64_t>(clumps_.size());
    for (const auto& cl : clumps_) {
      w.put<int>(cl.template_id);
      for (int k = 0; k < 3; ++k) w.put<double>(cl.position[k]);
      for (int k = 0; k < 4; ++k) w.put<double>(cl.orientation.coeffs()[k]);
    }
    w.put<std::uint8_t>(bed_settled_ ? 1 : 0);
    w.put(bed_porosity_);
    w.put(bed_coordination_);
    w.put_string(bed_rest_failures_);
    write_file_atomic(path, w.bytes());
  }

  void note_unsettled_pour() {
    if (bed_settled_) return;
    const std::string msg = fmt::format(
        "pour: the bed did not pass the rest test within ballast.settle_duration = {} s ({})",
        s_.number("ballast.settle_duration"), bed_rest_failures_);
    spdlog::warn("{}", msg);
    notes_ += msg + "; ";
  }

  void build_coupled() {
    g::EngineSettings es;
    es.contact =
        dem_contact_model(s_, {s_.string("ballast.material"), s_.string("sleeper.material")});
    es.time_step_fraction = s_.time.dem_dt_factor;
    es.threads = ctx_.threads;
    engine_ = g::Engine(es);
    const Material& bm = s_.material(s_.string("ballast.material"));
    const int m_ballast = engine_.add_material(dem_material(bm));
    const int m_emb = engine_.add_material(dem_material(s_.material("embankment")));
    const int m_sleeper =
        engine_.add_material(dem_material(s_.material(s_.string("sleeper.material"))));
    g::Material wall = dem_material(bm);
    wall.friction = 0.0;  // y-faces of the slice: rollers (DESIGN.md §6)
    const int m_wall = engine_.add_material(wall);
    (void)m_ballast;
    for (const auto& sh : library_.shapes)
      engine_.add_template(g::to_clump_template(sh, bm.density, 0));
    pack_mass_ = 0.0;
    // The stones numbered along the slice's long axis (granular::spatial_order, in
    // cells of the largest stone): the engine's thread parts are then cross-sections
    // of the bed, each with its share of the embankment contacts, whose narrow phase
    // and nodal forces run in the parts (docs/notes/coupling.md, Session 8). In pour
    // order one part would hold the whole bottom layer and all the interface work.
    std::vector<Eigen::Vector3d> centres;
    centres.reserve(clumps_.size());
    for (const auto& cl : clumps_) centres.push_back(cl.position);
    double cell = 0.0;
    for (const auto& sh : library_.shapes) cell = std::max(cell, 2.0 * sh.bounding_radius());
    const std::vector<std::int32_t> order =
        clumps_.empty() ? std::vector<std::int32_t>{} : g::spatial_order(centres, cell);
    for (const auto k : order) {
      const auto& cl = clumps_[static_cast<std::size_t>(k)];
      g::ClumpInit init;
      init.position = cl.position;
      init.orientation = cl.orientation;
      engine_.add_clump(cl.template_id, init);
      pack_mass_ += engine_.clump_template(cl.template_id).mass;
      clump_mass_.push_back(engine_.clump_template(cl.template_id).mass);
    }
    cp::FeSurfaceBoundaryOptions fo;
    fo.name = "embankment_top";
    fo.material = m_emb;
    fo.fe_load = cp::FeLoadSampling::HeldConstant;  // matches the Newmark option above
    // Extrapolated faces are second order in K dt / t_c (coupling/substep_limit.hpp),
    // so the automatic K is ~3x that of held ones at the same energy error; the
    // Rayleigh damping of [damping] keeps the high FE modes that spoil a velocity
    // prediction from ringing.
    fo.motion = s_.string("time.face_motion") == "held" ? cp::FaceMotion::Held
                                                        : cp::FaceMotion::Extrapolated;
    fo.initial_time = newmark_->time();
    interface_ = std::make_shared<cp::FeSurfaceBoundary>(*surface_, fo);
    engine_.add_boundary(interface_);
    const double w = s_.number("geometry.slice_width");
    engine_.add_boundary(std::make_shared<g::PlaneWall>("y_min", Eigen::Vector3d(0, 0, 0),
                                                        Eigen::Vector3d::UnitY(), m_wall));
    engine_.add_boundary(std::make_shared<g::PlaneWall>("y_max", Eigen::Vector3d(0, w, 0),
                                                        -Eigen::Vector3d::UnitY(), m_wall));
    // Held shoulders: the frictional planes the bed was settled against.
    std::vector<int> shoulder_walls;
    if (held_shoulders())
      for (auto& wall : g::side_walls(region(), m_emb))
        shoulder_walls.push_back(engine_.add_boundary(std::move(wall)));
    // The sleeper: a free rigid box on the ballast top, centred in x.
    const double L = s_.number("sleeper.length"), W = s_.number("sleeper.width"),
                 H = s_.number("sleeper.height");
    const double xc = 0.5 * s_.number("geometry.foundation_length");
    double top = emb_top_z_;
    const auto x = engine_.sphere_positions();
    const auto r = engine_.sphere_radii();
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (std::abs(x[i].x() - xc) <= 0.5 * L) top = std::max(top, x[i].z() + r[i]);
    }
    g::TriangleMesh box;
    box.add_box(Eigen::Vector3d(-0.5 * L, -0.5 * W, -0.5 * H),
                Eigen::Vector3d(0.5 * L, 0.5 * W, 0.5 * H));
    g::RigidPose pose;
    pose.position = Eigen::Vector3d(xc, 0.5 * w, top + 0.5 * H + 1e-3);
    sleeper_ = std::make_shared<g::RigidWall>("sleeper", box, m_sleeper, pose);
    const double ms = s_.material(s_.string("sleeper.material")).density * L * W * H;
    sleeper_mass_ = ms;
    sleeper_->set_free(ms,
                       Eigen::Vector3d(ms * (W * W + H * H) / 12, ms * (L * L + H * H) / 12,
                                       ms * (L * L + W * W) / 12),
                       Eigen::Vector3d(0, 0, -kG));
    if (s_.boolean("sleeper.vertical_only"))
      sleeper_->set_constraints(Eigen::Vector3d(0, 0, 1), true);
    std::shared_ptr<const LoadHistory> load = s_.load;
    // Before t_load0_ (seating) the sleeper carries the preload, ramped in;
    // from t_load0_ on, the load history.
    const double* t0 = &t_load0_;
    const std::function<double(double)> seat_load = [this](double t) {
      const double ramp = 0.05;  // [s] (1 - cos) ramp: no impact on the bed
      return preload_ * (t >= ramp ? 1.0 : 0.5 * (1.0 - std::cos(std::numbers::pi * t / ramp)));
    };
    auto sleeper_load = [load, t0, seat_load](double t) {
      return t < *t0 ? seat_load(t) : load->force(t - *t0);
    };
    sleeper_->set_load(
        [sleeper_load](double t) { return Eigen::Vector3d(0, 0, -sleeper_load(t)); });
    sleeper_index_ = engine_.add_boundary(sleeper_);
    footprint_ = L * W;
    emb_top_area_ = s_.number("geometry.embankment_top_width") * w;
    preload_ = s_.number("sleeper.preload_fraction") * peak_load();
    r_bound_ = 0.0;
    for (const auto& sh : library_.shapes) r_bound_ = std::max(r_bound_, sh.bounding_radius());
    const double dt = engine_.estimate_time_step();
    engine_.set_time_step(dt);
    cp::SubcyclingOptions so;
    // 0: the largest ratio that resolves the stiffest stone-embankment impact
    // (coupling::substep_limit); a given ratio above it is warned about.
    so.substeps = s_.time.fe_dem_ratio;
    so.dem_time_step = dt;
    so.contact = cp::stiffest_interface_contact(engine_, *interface_);
    dem_side_ =
        std::make_unique<DemSide>(engine_, [sleeper_load](double t) { return -sleeper_load(t); });
    dem_side_->walls = shoulder_walls;
    fe_side_ = std::make_unique<FeSide>(*newmark_);
    driver_ = std::make_unique<cp::SubcyclingDriver>(*dem_side_, *fe_side_, *interface_, so);
    // Work the load can do: peak force over a generous settlement of one stone size.
    double fmax = 0.0;
    for (int i = 0; i <= 1000; ++i)
      fmax = std::max(fmax, std::abs(load->force(load->period() * i / 1000.0)));
    load_work_bound_ = (fmax + ms * kG) * 0.05;
    spdlog::info(
        "stage coupled model: {} clumps / {} spheres on {} FE faces, DEM dt {:.4g} s, {} DEM "
        "steps per FE step ({}; the stiffest impact on the embankment lasts {:.3g} s, {:.0f} DEM "
        "steps, and allows {} at {:.0f} % energy error), FE dt {:.4g} s",
        engine_.clump_count(), engine_.sphere_count(), surface_->faces().size(), dt,
        driver_->options().substeps, s_.time.fe_dem_ratio == 0 ? "from the contact time" : "given",
        driver_->substep_limit().contact_duration, driver_->substep_limit().steps_per_contact,
        driver_->substep_limit().max_substeps, 100.0 * driver_->options().energy_tolerance,
        driver_->fe_time_step());
  }

  /// Largest value of the load history over a cycle [N].
  [[nodiscard]] double peak_load() const {
    double f = 0.0;
    for (int i = 0; i <= 2000; ++i)
      f = std::max(f, std::abs(s_.load->force(s_.load->period() * i / 2000.0)));
    return f;
  }

  // Seating (docs/DESIGN.md, the bed): the sleeper under a small preload,
  // ramped in, first with Cundall's local damping on the stones (the bed and
  // the sleeper equilibrate on the FE surface they were not poured on), then
  // without it, until the bed with the sleeper on it passes the rest test
  // twice in a row undamped; then the settlement is zeroed and the cycles start.
  void seat(ProgressLine& progress) {
    const double limit = s_.time.seat_duration;
    t_load0_ = 1e300;
    const g::RestCriteria rc = rest_criteria();
    const double d = mean_stone_diameter();
    const std::array<int, 1> loading{sleeper_index_};
    bool passed_once = false, at_rest = false;
    bool damped = s_.number("ballast.local_damping") > 0.0;
    if (damped) engine_.set_local_damping(s_.number("ballast.local_damping"));
    g::RestMeasures m;
    double next_check = 0.05 + rc.interval;  // after the preload's ramp
    std::vector<Eigen::Vector3d> earlier;    // clump centres at the previous check
    double t_earlier = 0.0, z_earlier = 0.0, vs_last = 0.0;
    while (driver_->time() < limit - 0.5 * driver_->fe_time_step()) {
      driver_->step();
      progress.update("seat sleeper", driver_->time(), limit, 0, s_.time.cycles, 0.0);
      if (stop_requested()) throw std::runtime_error("interrupted while seating the sleeper");
      if (driver_->time() < next_check) continue;
      next_check += rc.interval;
      m = earlier.empty()
              ? g::measure_rest(engine_, d, loading)
              : g::measure_rest(engine_, d, loading, earlier, driver_->time() - t_earlier);
      // The sleeper's speed as the clumps': its displacement since the last check.
      const double zs = sleeper_->pose().position.z();
      const double vs = earlier.empty() ? sleeper_->pose().velocity.norm()
                                        : std::abs(zs - z_earlier) / (driver_->time() - t_earlier);
      earlier.assign(engine_.clump_positions().begin(), engine_.clump_positions().end());
      t_earlier = driver_->time();
      z_earlier = zs;
      vs_last = vs;
      spdlog::debug("seating t = {:.4f} s{}: {}; sleeper {:.3g} m/s", driver_->time(),
                    damped ? " (damped)" : "", m.describe(), vs);
      const bool ok = m.at_rest(rc) && vs < rc.max_speed;
      if (ok && passed_once) {
        if (!damped) {
          at_rest = true;
          break;
        }
        // At rest with the damping: now it must hold without.
        damped = false;
        engine_.set_local_damping(0.0);
        passed_once = false;
        continue;
      }
      passed_once = ok;
    }
    engine_.set_local_damping(0.0);  // the loaded stage is undamped
    seat_rest_ = m;
    seat_time_ = driver_->time();
    if (!at_rest) {
      std::string why = m.failures(rc);
      const double vs = vs_last;
      if (!(vs < rc.max_speed))
        why += fmt::format("{}sleeper moving at {:.3g} m/s (limit {:.3g})", why.empty() ? "" : ", ",
                           vs, rc.max_speed);
      const std::string msg = fmt::format(
          "seating: the bed with the sleeper under its {:.4g} N preload did not come to rest "
          "within time.seat_duration = {} s: {}. Raise time.seat_duration (or "
          "ballast.settle_duration for a denser pour), or set rest.require = false to load it "
          "anyway",
          preload_, limit, why.empty() ? "the test did not pass twice in a row" : why);
      if (s_.boolean("rest.require")) throw std::runtime_error(msg);
      spdlog::warn("{}", msg);
      notes_ += msg + "; ";
    }
    t_load0_ = driver_->time();
    dem_side_->seconds = fe_side_->seconds = 0.0;  // the split covers the loaded stage only
    sleeper_z0_ = sleeper_->pose().position.z();
    steps_before_load_ = engine_.step_count();
    // The observation points' displacement at rest is the zero of their settlement.
    std::vector<double> row;
    obs_zero_.assign(obs_.size(), 0.0);
    sample(row);
    for (std::size_t i = 0; i < obs_.size(); ++i) obs_zero_[i] = row[10 + i];
    top_stress_zero_ = std::abs(interface_->force().z()) / emb_top_area_;
    seat_coordination_ = engine_.coordination_number();
    // The stresses of the seated state (geostatic + ballast + preload) are the
    // reference of the traffic part.
    ref_szz_.clear();
    for (const auto& p : model_->material_points()) ref_szz_.push_back(p.stress[2]);
    spdlog::info(
        "stage seat sleeper: {:.3f} s under a {:.4g} N preload, {}; sleeper at z = {:.4f} m; {}",
        seat_time_, preload_, at_rest ? "at rest" : "NOT at rest", sleeper_z0_, m.describe());
  }

  void track_stress() {
    max_ballast_ = std::max(max_ballast_, std::abs(sleeper_->force().z()) / footprint_);
    max_top_ =
        std::max(max_top_, std::abs(interface_->force().z()) / emb_top_area_ - top_stress_zero_);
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

  const Scenario& s_;
  SimulationContext ctx_;
  c::PvdCollection particles_pvd_, chains_pvd_, fe_pvd_;
  g::TemplateLibrary library_;
  std::vector<g::PackedClump> clumps_;
  std::unique_ptr<c::Model> model_;
  std::unique_ptr<c::Newmark> newmark_;
  std::unique_ptr<c::FaceSetSurface> surface_;
  Eigen::VectorXd gravity_;
  std::vector<double> geo_szz_, ref_szz_, gauss_volume_, obs_zero_;
  std::string support_set_;
  /// The substructure's cross-section [m] (the stones-in-model check's surface).
  struct Section {
    double foundation_length = 0.0, foundation_height = 0.0;
    double embankment_bottom = 0.0, embankment_top = 0.0, embankment_height = 0.0;
  } section_;
  std::vector<Eigen::Vector3d> gauss_xyz_;
  std::vector<Located> obs_;
  g::Engine engine_;
  std::shared_ptr<cp::FeSurfaceBoundary> interface_;
  std::shared_ptr<g::RigidWall> sleeper_;
  std::unique_ptr<DemSide> dem_side_;
  std::unique_ptr<FeSide> fe_side_;
  std::unique_ptr<cp::SubcyclingDriver> driver_;
  double t_load0_ = 0.0, sleeper_z0_ = 0.0, footprint_ = 1.0, pack_mass_ = 0.0;
  double sleeper_mass_ = 0.0, interface_impulse_z_ = 0.0;
  std::vector<double> clump_mass_;
  double load_work_bound_ = 0.0, emb_top_z_ = 0.0, mid_y_ = 0.0, gauss_band_ = 0.0;
  int emb_block_ = 1, sleeper_index_ = -1;
  double emb_top_area_ = 1.0, preload_ = 0.0, r_bound_ = 0.0, top_stress_zero_ = 0.0;
  double max_top_ = 0.0, seat_time_ = 0.0, seat_coordination_ = 0.0;
  bool bed_settled_ = false;
  double bed_porosity_ = 0.0, bed_coordination_ = 0.0;
  std::string bed_rest_failures_;
  g::RestMeasures seat_rest_;
  std::vector<std::vector<double>> per_cycle_obs_;
  std::int64_t steps_before_load_ = 0;
  std::vector<double> per_cycle_sleeper_, per_cycle_emb_, per_cycle_fdn_, frame_times_;
  double max_ballast_ = 0.0, max_emb_ = 0.0, max_fdn_ = 0.0;
  std::string notes_;
};

}  // namespace

std::unique_ptr<Simulation> make_track_simulation(const Scenario& s, const SimulationContext& ctx) {
  return std::make_unique<TrackSimulation>(s, ctx);
}

}  // namespace trackbed::app::detail
