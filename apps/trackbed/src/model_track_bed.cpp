// The track model's bed: clump templates, the pour and its cache, the bed's checks.
#include "dem_common.hpp"
#include "model_track.hpp"
#include "trackbed/app/output.hpp"
#include "trackbed/app/run_control.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace trackbed::app::detail {

// A stone outside the model (below the FE surface it stands on, outside
// the slice, thrown far above the bed) is an error: the DEM would go on
// without it.
void TrackSimulation::check_stones_in_model() const {
  const double fl = s_.geometry.foundation_length;
  const double w = s_.geometry.slice_width;
  const double ceiling = emb_top_z_ + s_.geometry.ballast_height + s_.sleeper.height + 0.5;
  const auto xs = engine_.clump_positions();
  for (std::size_t k = 0; k < xs.size(); ++k) {
    const Eigen::Vector3d& x = xs[k];
    std::string where;
    const double x_hi = half_section() ? 0.5 * fl : fl;  // a half section's symmetry plane
    if (x.x() < 0.0 || x.x() > x_hi) {
      where = fmt::format("beyond the model's ends x = 0 / {} m", x_hi);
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

double TrackSimulation::surface_z(double x) const {
  const Section& g = section_;  // read once from the scenario: called per clump
  const double dx = std::abs(x - 0.5 * g.foundation_length);  // from the centre line
  if (dx <= 0.5 * g.embankment_top) return g.foundation_height + g.embankment_height;
  if (dx >= 0.5 * g.embankment_bottom) return g.foundation_height;
  return g.foundation_height + g.embankment_height * (0.5 * g.embankment_bottom - dx) /
                                   (0.5 * (g.embankment_bottom - g.embankment_top));
}

int TrackSimulation::stones_outside_bed() const {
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

std::string TrackSimulation::cache_key(const std::string& what, const std::string& text) const {
  return fmt::format("{}_{:08x}", what, crc32(text));
}

void TrackSimulation::build_templates(ProgressLine&) {
  std::ostringstream key;
  const Ballast& b = s_.ballast;
  key << b.template_count << ' ' << b.spheres_per_clump << ' ' << b.elongation << ' ' << b.flatness
      << ' ' << b.size_factor << ' ' << s_.seed
      << " growth-2";  // the generator's version: new shapes never reuse old caches
  const g::SieveGradation grading = gradation();
  for (double v : grading.sieve()) key << ' ' << v;
  for (double v : grading.passing()) key << ' ' << v;
  const auto path = ctx_.cache_dir / (cache_key("templates", key.str()) + ".txt");
  if (b.cache && std::filesystem::exists(path)) {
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

g::BallastPackParams TrackSimulation::pack_params() const {
  g::BallastPackParams p;
  const Ballast& b = s_.ballast;
  p.stone = dem_material(s_.material(b.material));
  p.boundary_material = dem_material(s_.material("embankment"));
  p.local_damping = b.local_damping;
  p.max_settle_time = b.settle_duration;  // >= 0.05 s (the schema's range)
  p.vibration_time = b.vibration_duration;
  p.time_step_fraction = s_.time.dem_dt_factor;
  p.seed = s_.seed;
  p.threads = ctx_.threads;
  p.pour_friction = b.pour_friction;
  p.pour_youngs_modulus = b.pour_young_modulus;
  p.pour_stiffening_time = b.pour_stiffening_time;
  p.shoulders = held_shoulders() ? g::Shoulders::Held : g::Shoulders::Free;
  p.rest = rest_criteria();
  return p;
}

g::RestCriteria TrackSimulation::rest_criteria() const {
  g::RestCriteria r;
  r.kinetic_energy_fraction = s_.rest.kinetic_energy;
  r.unbalanced_force_ratio = s_.rest.unbalanced_force;
  r.max_speed = s_.rest.max_speed;
  r.reaction_tolerance = s_.rest.reaction_tolerance;
  r.interval = s_.rest.interval;
  return r;
}

double TrackSimulation::mean_stone_diameter() const {
  double d = 0.0;
  for (const auto& sh : library_.shapes) d += sh.equivalent_diameter();
  return library_.shapes.empty() ? 0.0 : d / static_cast<double>(library_.shapes.size());
}

g::PackRegion TrackSimulation::region() const {
  const Geometry& geo = s_.geometry;
  const double fl = geo.foundation_length;
  const double bb = geo.ballast_bottom_width;
  auto r = g::PackRegion::trapezoid(0.5 * (fl - bb), emb_top_z_, bb, geo.ballast_top_width,
                                    geo.ballast_height, 0.0, geo.slice_width);
  r.periodic_y = false;
  if (is_section()) r.roller_y = true;  // the section's ends: rollers, also in the pour
  if (half_section()) {
    // The half x <= fl / 2: the trapezoid's left half, its cut a symmetry plane.
    const double x0 = 0.5 * (fl - bb), xc = 0.5 * fl, h = geo.ballast_height;
    const double xt = 0.5 * (fl - geo.ballast_top_width);
    r.profile = {{x0, emb_top_z_}, {xc, emb_top_z_}, {xc, emb_top_z_ + h}, {xt, emb_top_z_ + h}};
    r.symmetry_x_max = true;
    r.roller_y = true;
  }
  return r;
}

std::shared_ptr<g::PlaneWall> TrackSimulation::embankment_top_floor() const {
  return std::make_shared<g::PlaneWall>("embankment_top_plane", Eigen::Vector3d(0, 0, emb_top_z_),
                                        Eigen::Vector3d::UnitZ(), 1);
}

void TrackSimulation::take_bed_verdict(const g::BallastPackReport& rep, double porosity) {
  bed_settled_ = rep.settled;
  bed_porosity_ = porosity;
  bed_coordination_ = rep.coordination_number;
  bed_rest_failures_ = rep.rest_failures;
}

std::string TrackSimulation::pack_key() const {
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
    // Only where given: the beds cached before the key existed keep their keys.
    if (m.reference_impact_speed > 0.0) key << "v_ref " << m.reference_impact_speed << ' ';
  }
  key << pp.local_damping << ' ' << pp.max_settle_time << ' ' << pp.vibration_time << ' ' << pp.seed
      << ' ' << pp.time_step_fraction << ' ' << pp.threads << ' ' << pp.pour_friction << ' '
      << static_cast<int>(pp.shoulders) << ' ' << pp.rest.kinetic_energy_fraction << ' '
      << pp.rest.unbalanced_force_ratio << ' ' << pp.rest.max_speed << ' '
      << pp.rest.reaction_tolerance << ' ' << pp.rest.interval << ' ' << emb_top_z_ << ' '
      << region().volume();
  // Only where given: the beds cached before the key existed keep their keys.
  if (pp.pour_youngs_modulus > 0.0)
    key << " pour_E " << pp.pour_youngs_modulus << " stiffened " << pp.pour_stiffening_time;
  key << " pack-5";  // the packer's version: a changed packing never reuses old beds
  // A section's rollers are the stone's material since session 21 (pack_ballast).
  if (is_section()) key << " rollers of stone";
  return key.str();
}

void TrackSimulation::pack(ProgressLine& progress) {
  if (crib_bed()) {
    pack_cribs(progress);
    return;
  }
  const auto pp = pack_params();
  const auto path = ctx_.cache_dir / (cache_key("pack", pack_key()) + ".bin");
  if (s_.ballast.cache && std::filesystem::exists(path)) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string bytes = ss.str();
    ByteReader r(bytes);
    read_clumps(r);
    read_bed_verdict(r);
    spdlog::info("stage pour and settle: {} clumps from the cache {} (core porosity {:.3f}{})",
                 clumps_.size(), path.string(), bed_porosity_,
                 bed_settled_ ? "" : "; the pour had not come to rest: " + bed_rest_failures_);
    note_unsettled_pour();
    return;
  }
  spdlog::info("stage pour and settle: packing the ballast layer (this is cached)");
  g::BallastPackParams watched = pp;
  watched.progress = pour_progress(progress);
  const g::BallastPack pk =
      g::pack_ballast(library_, gradation(), region(), embankment_top_floor(), watched);
  progress.finish();
  clumps_ = pk.clumps;
  const auto& rep = pk.report;
  take_bed_verdict(rep, rep.porosity);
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
  write_clumps(w);
  write_bed_verdict(w);
  write_file_atomic(path, w.bytes());
}

std::function<void(const g::PackProgress&)> TrackSimulation::pour_progress(ProgressLine& progress) {
  // The pour's progress line: its time against the latest it can end (each
  // phase stops early once the rest test holds) and what the test still lacks.
  // Its rate counts the steps of this run alone: a pour resumed from a cache
  // point reports the steps of the phases before it too.
  const auto wall0 = std::chrono::steady_clock::now();
  return [&progress, wall0, steps0 = std::int64_t{-1}](const g::PackProgress& pr) mutable {
    if (steps0 < 0) steps0 = pr.steps;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    progress.update("pour", pr.time, pr.time_bound, 0, 0,
                    wall > 0.0 ? static_cast<double>(pr.steps - steps0) * pr.spheres / wall : 0.0,
                    fmt::format("phase {}/{} {}{}{}", pr.phase_index, pr.phase_count, pr.phase,
                                pr.rest.empty() ? "" : "; rest: ", pr.rest),
                    true);
    // A stop signal ends the run here too (the seating and the probe check it
    // alike): a section's pour takes an hour and more.
    if (stop_requested())
      throw std::runtime_error(fmt::format(
          "interrupted in the pour (phase {}/{} {}, t = {:.4g} s): a pour is cached only at the "
          "end of a stage (a section's layer under the sleepers, its cribs poured, then "
          "settled), so this stage's work is lost; run again to go on from the last",
          pr.phase_index, pr.phase_count, pr.phase, pr.time));
  };
}

void TrackSimulation::write_clumps(ByteWriter& w) const {
  w.put<std::uint64_t>(clumps_.size());
  for (const auto& cl : clumps_) {
    w.put<int>(cl.template_id);
    for (int k = 0; k < 3; ++k) w.put<double>(cl.position[k]);
    for (int k = 0; k < 4; ++k) w.put<double>(cl.orientation.coeffs()[k]);
  }
}

void TrackSimulation::read_clumps(ByteReader& r) {
  clumps_.resize(r.get<std::uint64_t>());
  for (auto& cl : clumps_) {
    cl.template_id = r.get<int>();
    for (int k = 0; k < 3; ++k) cl.position[k] = r.get<double>();
    // One read per statement: the order of evaluation of function
    // arguments is unspecified (GCC reads them right to left).
    for (int k = 0; k < 4; ++k) cl.orientation.coeffs()[k] = r.get<double>();
  }
}

// The bed's verdict and measures travel with it.
void TrackSimulation::write_bed_verdict(ByteWriter& w) const {
  w.put<std::uint8_t>(bed_settled_ ? 1 : 0);
  w.put(bed_porosity_);
  w.put(bed_coordination_);
  w.put_string(bed_rest_failures_);
}

void TrackSimulation::read_bed_verdict(ByteReader& r) {
  bed_settled_ = r.get<std::uint8_t>() != 0;
  bed_porosity_ = r.get<double>();
  bed_coordination_ = r.get<double>();
  bed_rest_failures_ = r.get_string();
}

void TrackSimulation::note_unsettled_pour() {
  if (bed_settled_) return;
  const std::string msg = fmt::format(
      "pour: the bed did not pass the rest test within ballast.settle_duration = {} s ({})",
      s_.ballast.settle_duration, bed_rest_failures_);
  spdlog::warn("{}", msg);
  notes_ += msg + "; ";
}

}  // namespace trackbed::app::detail
