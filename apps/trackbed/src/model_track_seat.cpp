// The track model's coupled assembly and the seating of the sleeper on the bed.
#include "dem_common.hpp"
#include "model_track.hpp"
#include "trackbed/app/plastic_zone.hpp"
#include "trackbed/app/run_control.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/granular/spatial_order.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>

namespace trackbed::app::detail {

void TrackSimulation::build_coupled() {
  g::EngineSettings es;
  es.contact = dem_contact_model(s_, {s_.ballast.material, s_.sleeper.material});
  es.time_step_fraction = s_.time.dem_dt_factor;
  es.threads = ctx_.threads;
  engine_ = g::Engine(es);
  const Material& bm = s_.material(s_.ballast.material);
  const int m_ballast = engine_.add_material(dem_material(bm));
  const int m_emb = engine_.add_material(dem_material(s_.material("embankment")));
  const int m_sleeper = engine_.add_material(dem_material(s_.material(s_.sleeper.material)));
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
  // The coupled model derives the interface's load sampling from the Newmark
  // options (build_fe), checks m_emb's E and nu against the embankment's FE
  // material and starts the interface at the FE time; m_emb is the engine's
  // copy that the held shoulders share.
  cp::CoupledModelOptions co;
  co.interface.name = "embankment_top";
  // Extrapolated faces are second order in K dt / t_c (coupling/substep_limit.hpp),
  // so the automatic K is ~3x that of held ones at the same energy error; the
  // Rayleigh damping of [damping] keeps the high FE modes that spoil a velocity
  // prediction from ringing.
  co.interface.motion =
      s_.time.face_motion == "held" ? cp::FaceMotion::Held : cp::FaceMotion::Extrapolated;
  co.surface_material = m_emb;
  // With free shoulders the support spans the embankment and the foundation;
  // the stones' contact law takes the embankment's E and nu on all of it.
  const auto& blocks = model_->mesh().block_names;
  if (std::find(blocks.begin(), blocks.end(), "embankment") != blocks.end())
    co.surface_block = "embankment";
  // 0: the largest ratio that resolves the stiffest stone-embankment impact
  // (coupling::substep_limit); a given ratio above it is warned about.
  co.substeps = s_.time.fe_dem_ratio;
  coupled_ = std::make_unique<cp::CoupledModel>(engine_, *newmark_, support_set_, co);
  const double w = s_.geometry.slice_width;
  engine_.add_boundary(std::make_shared<g::PlaneWall>("y_min", Eigen::Vector3d(0, 0, 0),
                                                      Eigen::Vector3d::UnitY(), m_wall));
  engine_.add_boundary(std::make_shared<g::PlaneWall>("y_max", Eigen::Vector3d(0, w, 0),
                                                      -Eigen::Vector3d::UnitY(), m_wall));
  // Held shoulders: the frictional planes the bed was settled against.
  std::vector<int> shoulder_walls;
  if (held_shoulders())
    for (auto& wall : g::side_walls(region(), m_emb))
      shoulder_walls.push_back(engine_.add_boundary(std::move(wall)));
  // The sleeper(s): free rigid boxes on the ballast top, centred in x; a
  // section's N along y at the spacing s, centred in their tributary widths.
  // A half section's sleepers are the halves x <= xc of the whole ones.
  const bool half = half_section();
  const double L = (half ? 0.5 : 1.0) * s_.sleeper.length, W = s_.sleeper.width,
               H = s_.sleeper.height;
  const double xc = 0.5 * s_.geometry.foundation_length - (half ? 0.5 * L : 0.0);
  const double ms = s_.material(s_.sleeper.material).density * L * W * H;
  sleeper_mass_ = ms;
  std::shared_ptr<const LoadHistory> load = s_.load;
  // Before t_load0_ (seating) a sleeper carries the preload, ramped in; from
  // t_load0_ on, the slice's sleeper the load history and a section's its
  // rail pad (lay_rail) alone.
  const double* t0 = &t_load0_;
  const std::function<double(double)> seat_load = [this](double t) {
    // (1 - cos) ramps over 0.05 s: no impact on the bed. The preload from
    // t = 0; the stiffness probe's (probe_support) from probe_up_.
    const auto ramp = [](double tau) {
      constexpr double kRamp = 0.05;  // [s]
      return tau <= 0.0     ? 0.0
             : tau >= kRamp ? 1.0
                            : 0.5 * (1.0 - std::cos(std::numbers::pi * tau / kRamp));
    };
    // The probe's two cycles of kProbeCycle: on over a ramp, held, off, held.
    double probe = 0.0;
    if (t > probe_up_ && t < probe_up_ + 2.0 * kProbeCycle) {
      const double phase = std::fmod(t - probe_up_, kProbeCycle);
      probe = probe_force_ * (ramp(phase) - ramp(phase - 0.5 * kProbeCycle));
    }
    return preload_ * ramp(t) + probe;
  };
  const bool section = is_section();
  auto sleeper_load = [load, t0, seat_load, section](double t) {
    return t < *t0 ? seat_load(t) : section ? 0.0 : load->force(t - *t0);
  };
  const int n = s_.section.sleepers;
  const double spacing = section ? s_.load_parameters.train.sleeper_spacing : w;
  sleepers_.clear();
  sleeper_indices_.clear();
  for (int j = 0; j < n; ++j) {
    const int b = add_sleeper(xc, (j + 0.5) * spacing, m_sleeper);
    sleepers_.back()->set_load(
        [sleeper_load](double t) { return Eigen::Vector3d(0, 0, -sleeper_load(t)); });
    if (j == n / 2) sleeper_index_ = b;
  }
  sleeper_ = sleepers_[static_cast<std::size_t>(n / 2)];
  footprint_ = L * W;
  emb_top_area_ = (half ? 0.5 : 1.0) * s_.geometry.embankment_top_width * w;
  if (half) engine_.add_boundary(g::symmetry_wall(region(), m_wall));
  // A section's sleeper carries a rail seat's share DF P of a wheel (the load
  // rule's, DESIGN.md §6); the slice the slice load.
  preload_ = s_.sleeper.preload_fraction *
             (section ? s_.slice_load->distribution_factor * rail_wheel_load() : peak_load());
  r_bound_ = 0.0;
  for (const auto& sh : library_.shapes) r_bound_ = std::max(r_bound_, sh.bounding_radius());
  const double dt = engine_.estimate_time_step();
  engine_.set_time_step(dt);
  impulses_.load_z = [sleeper_load, n](double t) { return -n * sleeper_load(t); };
  impulses_.walls = shoulder_walls;
  coupled_->set_observer(&impulses_);
  coupled_->start();
  const cp::SubcyclingDriver& driver = coupled_->driver();
  // Work the load can do: peak force over a generous settlement of one stone size.
  double fmax = 0.0;
  for (int i = 0; i <= 1000; ++i)
    fmax = std::max(fmax, std::abs(load->force(load->period() * i / 1000.0)));
  // A section's rail carries at most a bogie's two wheels at once, a
  // generous four here.
  if (section) fmax = 4.0 * rail_wheel_load();
  load_work_bound_ = (fmax + n * ms * kG) * 0.05;
  spdlog::info(
      "stage coupled model: {} clumps / {} spheres on {} FE faces, DEM dt {:.4g} s, {} DEM "
      "steps per FE step ({}; the stiffest impact on the embankment lasts {:.3g} s, {:.0f} DEM "
      "steps, and allows {} at {:.0f} % energy error), FE dt {:.4g} s",
      engine_.clump_count(), engine_.sphere_count(), coupled_->surface().faces().size(), dt,
      driver.options().substeps, s_.time.fe_dem_ratio == 0 ? "from the contact time" : "given",
      driver.substep_limit().contact_duration, driver.substep_limit().steps_per_contact,
      driver.substep_limit().max_substeps, 100.0 * driver.options().energy_tolerance,
      driver.fe_time_step());
}

int TrackSimulation::add_sleeper(double xc, double yc, int material) {
  const double L = (half_section() ? 0.5 : 1.0) * s_.sleeper.length, W = s_.sleeper.width,
               H = s_.sleeper.height;
  double top = emb_top_z_;
  const auto x = engine_.sphere_positions();
  const auto r = engine_.sphere_radii();
  const bool section = is_section();
  for (std::size_t i = 0; i < x.size(); ++i) {
    // The slice's sleeper spans the slice: every sphere under its length.
    if (std::abs(x[i].x() - xc) <= 0.5 * L && (!section || std::abs(x[i].y() - yc) <= 0.5 * W))
      top = std::max(top, x[i].z() + r[i]);
  }
  g::TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.5 * L, -0.5 * W, -0.5 * H),
              Eigen::Vector3d(0.5 * L, 0.5 * W, 0.5 * H));
  g::RigidPose pose;
  pose.position = Eigen::Vector3d(xc, yc, top + 0.5 * H + 1e-3);
  // In a crib bed, where the bed was poured around it.
  if (sleepers_.size() < crib_sleeper_centres_.size())
    pose.position = crib_sleeper_centres_[sleepers_.size()];
  const std::string name =
      section ? fmt::format("sleeper{}", sleepers_.size() + 1) : std::string("sleeper");
  auto sl = std::make_shared<g::RigidWall>(name, box, material, pose);
  const double ms = sleeper_mass_;
  sl->set_free(ms,
               Eigen::Vector3d(ms * (W * W + H * H) / 12, ms * (L * L + H * H) / 12,
                               ms * (L * L + W * W) / 12),
               Eigen::Vector3d(0, 0, -kG));
  if (s_.sleeper.vertical_only) sl->set_constraints(Eigen::Vector3d(0, 0, 1), true);
  sleepers_.push_back(sl);
  sleeper_indices_.push_back(engine_.add_boundary(sl));
  return sleeper_indices_.back();
}

double TrackSimulation::peak_load() const {
  double f = 0.0;
  for (int i = 0; i <= 2000; ++i)
    f = std::max(f, std::abs(s_.load->force(s_.load->period() * i / 2000.0)));
  return f;
}

// Runs the coupled model until the bed with the sleepers passes the rest
// test twice in a row (first with Cundall's local damping where `damped`,
// then without), or for `duration` [s]; true at rest. The test starts after
// the load's 0.05 s ramp.
bool TrackSimulation::come_to_rest(ProgressLine& progress, const char* stage, double duration,
                                   bool damped, g::RestMeasures& m, double& vs_last) {
  const g::RestCriteria rc = rest_criteria();
  const double d = mean_stone_diameter();
  // The loading bodies of the rest test: the sleeper(s), in boundary order.
  const std::vector<int>& loading = sleeper_indices_;
  bool passed_once = false;
  if (damped) engine_.set_local_damping(s_.ballast.local_damping);
  const double t_start = coupled_->time(), limit = t_start + duration;
  double next_check = t_start + 0.05 + rc.interval;
  std::vector<Eigen::Vector3d> earlier;  // clump centres at the previous check
  double t_earlier = 0.0;
  std::vector<double> z_earlier(sleepers_.size(), 0.0);
  const auto wall_start = std::chrono::steady_clock::now();
  const std::int64_t steps0 = engine_.step_count();
  bool at_rest = false;
  while (coupled_->time() < limit - 0.5 * coupled_->fe_time_step()) {
    coupled_->step();
    const double wall = std::max(
        1e-9, std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count());
    progress.update(stage, coupled_->time() - t_start, duration, 0, s_.time.cycles,
                    static_cast<double>(engine_.step_count() - steps0) *
                        static_cast<double>(engine_.sphere_count()) / wall);
    if (stop_requested()) throw std::runtime_error(fmt::format("interrupted in stage {}", stage));
    if (coupled_->time() < next_check) continue;
    next_check += rc.interval;
    m = earlier.empty()
            ? g::measure_rest(engine_, d, loading)
            : g::measure_rest(engine_, d, loading, earlier, coupled_->time() - t_earlier);
    // A sleeper's speed as the clumps': its displacement since the last
    // check; the fastest sleeper's.
    double vs = 0.0;
    for (std::size_t j = 0; j < sleepers_.size(); ++j) {
      const double zs = sleepers_[j]->pose().position.z();
      vs = std::max(vs, earlier.empty()
                            ? sleepers_[j]->pose().velocity.norm()
                            : std::abs(zs - z_earlier[j]) / (coupled_->time() - t_earlier));
      z_earlier[j] = zs;
    }
    earlier.assign(engine_.clump_positions().begin(), engine_.clump_positions().end());
    t_earlier = coupled_->time();
    vs_last = vs;
    // "seating t = ": the log's record of the seating (track_run_test counts it).
    spdlog::debug("seating t = {:.4f} s{}: {}; sleeper {:.3g} m/s", coupled_->time(),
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
  return at_rest;
}

// Seating (docs/DESIGN.md, the bed): the sleeper under a small preload,
// ramped in (a section's sleepers first probed for the extension's
// stiffness, probe_support), first with Cundall's local damping on the
// stones (the bed and the sleeper equilibrate on the FE surface they were not
// poured on), then without it, until the bed with the sleeper on it passes
// the rest test twice in a row undamped; then the settlement is zeroed and
// the cycles start.
void TrackSimulation::seat(ProgressLine& progress) {
  const double limit = s_.time.seat_duration;
  t_load0_ = 1e300;
  probe_up_ = 1e300;
  const g::RestCriteria rc = rest_criteria();
  // The probe first: the bed then comes to rest after it, under the preload.
  if (is_section() && s_.section.end_seats > 0 && s_.section.end_stiffness == "measured")
    probe_support(progress);
  g::RestMeasures m;
  double vs_last = 0.0;
  const bool at_rest =
      come_to_rest(progress, "seat sleeper", limit, s_.ballast.local_damping > 0.0, m, vs_last);
  seat_rest_ = m;
  seat_time_ = coupled_->time();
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
    if (s_.rest.require) throw std::runtime_error(msg);
    spdlog::warn("{}", msg);
    notes_ += msg + "; ";
  }
  t_load0_ = coupled_->time();
  coupled_->reset_wall_times();  // the split covers the loaded stage only
  engine_.reset_step_timings();
  sleeper_z0_ = sleeper_->pose().position.z();
  sleeper_z0s_.clear();
  for (const auto& sl : sleepers_) sleeper_z0s_.push_back(sl->pose().position.z());
  if (is_section()) {
    plastic_before_loading_ =
        plastic_zone(*model_, gauss_volume_, gauss_xyz_, s_.output.plastic_strain_threshold,
                     emb_top_z_, emb_block_)
            .volume;
    lay_rail();
  }
  steps_before_load_ = engine_.step_count();
  // The observation points' displacement at rest is the zero of their settlement.
  std::vector<double> row;
  obs_zero_.assign(obs_.size(), 0.0);
  sample(row);
  for (std::size_t i = 0; i < obs_.size(); ++i) obs_zero_[i] = row[10 + i];
  zero_grid();
  top_stress_zero_ = std::abs(coupled_->interface().force().z()) / emb_top_area_;
  seat_coordination_ = engine_.coordination_number();
  // The stresses of the seated state (geostatic + ballast + preload) are the
  // reference of the traffic part.
  ref_szz_.clear();
  for (const auto& p : model_->material_points()) ref_szz_.push_back(p.stress[2]);
  spdlog::info(
      "stage seat sleeper: {:.3f} s under a {:.4g} N preload, {}; sleeper at z = {:.4f} m; {}",
      seat_time_, preload_, at_rest ? "at rest" : "NOT at rest", sleeper_z0_, m.describe());
}

// The section's sleepers' support stiffness, for an extension of the same
// track (DESIGN.md §9): on the freshly laid sleepers under their preload,
// two cycles of a rail seat's share DF P of a wheel, each on over a 0.05 s
// ramp, held, off, held (kProbeCycle). The first loading beds the stones in
// (k_load, its secant); the second cycle's rebound gives the unloading
// stiffness k_s = DF P / rebound, the elastic one the wheels then see. Fixed
// times, not a rest test: a loose bed creeps under a held load for seconds.
void TrackSimulation::probe_support(ProgressLine& progress) {
  const std::size_t n = sleepers_.size();
  auto heights = [this, n] {
    std::vector<double> z(n);
    for (std::size_t j = 0; j < n; ++j) z[j] = sleepers_[j]->pose().position.z();
    return z;
  };
  auto mean_drop = [n](const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0.0;
    for (std::size_t j = 0; j < n; ++j) d += a[j] - b[j];
    return d / static_cast<double>(n);
  };
  probe_force_ = s_.slice_load->distribution_factor * rail_wheel_load();
  probe_up_ = coupled_->time() + 0.05;  // after the preload's ramp
  const auto wall_start = std::chrono::steady_clock::now();
  const std::int64_t steps0 = engine_.step_count();
  auto run_to = [&](double t) {
    while (coupled_->time() < t - 0.5 * engine_.time_step()) {
      coupled_->step();
      const double wall = std::max(
          1e-9,
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count());
      progress.update("probe", coupled_->time(), probe_up_ + 2.0 * kProbeCycle, 0, s_.time.cycles,
                      static_cast<double>(engine_.step_count() - steps0) *
                          static_cast<double>(engine_.sphere_count()) / wall);
      if (stop_requested()) throw std::runtime_error("interrupted in the stiffness probe");
    }
  };
  run_to(probe_up_);
  const std::vector<double> z0 = heights();
  run_to(probe_up_ + 0.5 * kProbeCycle);
  const std::vector<double> z1 = heights();
  run_to(probe_up_ + 1.5 * kProbeCycle);
  const std::vector<double> z2 = heights();
  run_to(probe_up_ + 2.0 * kProbeCycle);
  const std::vector<double> z3 = heights();
  const double down = mean_drop(z0, z1), up = mean_drop(z3, z2);
  if (!(down > 0.0) || !(up > 0.0))
    throw std::runtime_error(fmt::format(
        "the stiffness probe of the section's sleepers (two cycles of DF P = {:.4g} N) measured "
        "no stiffness: the sleepers went down {:.4g} mm on the first loading and came back "
        "{:.4g} mm on the second unloading; give the extension the load rule's stiffness with "
        "section.end_stiffness = \"track_modulus\"",
        probe_force_, 1e3 * down, 1e3 * up));
  probe_k_load_ = probe_force_ / down;
  probe_k_unload_ = probe_force_ / up;
  end_support_k_ = probe_k_unload_;
  const double part = half_section() ? 0.5 : 1.0;
  const double k_pad = part * s_.section.pad_stiffness;
  const double k_eq = k_pad * end_support_k_ / (k_pad + end_support_k_);
  spdlog::info(
      "stage probe: the sleepers under DF P = {:.4g} N: down {:.4g} mm on the first loading "
      "(secant {:.4g} N/m), back {:.4g} mm on the second unloading ({:.4g} N/m, the "
      "extension's support); with the pad a track modulus of {:.4g} MN/m^2 (the load rule's "
      "load.train.track_modulus: {:.4g} MN/m^2); {:.4g} mm settled in the probe",
      probe_force_, 1e3 * down, probe_k_load_, 1e3 * up, probe_k_unload_,
      k_eq / part / s_.load_parameters.train.sleeper_spacing / 1e6,
      s_.load_parameters.train.track_modulus / 1e6, 1e3 * mean_drop(z0, z3));
}

}  // namespace trackbed::app::detail
